// mo-ppo-lag (algos/multi_objective.h) on front-bandit, whose front r1^p + r2^p = 1 is known in
// closed form: the linear scalarisation w1 r1 + w2 r2 is maximised at tan(pi theta / 2) =
// (w2 / w1)^(1 / (2 - 2/p)) for p > 1, and for p < 1 at the end of the front with the larger
// weight (the objective is convex in the front's parameter there). The expected values are these
// formulas, not the learner's output.
#include <gtest/gtest.h>

#include <cmath>

#include "algos/multi_objective.h"
#include "algos/pareto.h"
#include "envs/front_bandit.h"
#include "envs/weight_conditioned.h"

namespace tailsafe::algos {
namespace {

struct Point {
  double r1, r2;
};

// The closed-form optimum of w1 r1 + w2 r2 on the front of exponent p > 1.
Point Optimum(double w1, double w2, double p) {
  const double phi = std::atan2(std::pow(w2, 1 / (2 - 2 / p)), std::pow(w1, 1 / (2 - 2 / p)));
  return {std::pow(std::cos(phi), 2 / p), std::pow(std::sin(phi), 2 / p)};
}

OnPolicyOptions Options() {
  OnPolicyOptions o;
  o.num_threads = 1;
  return o;
}

std::unique_ptr<MoPpoLag> Make(double p, const MultiObjectiveOptions& mo, std::uint64_t seed) {
  envs::FrontBanditOptions fo;
  fo.front_shape = p;
  const OnPolicyOptions o = Options();
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) {
    auto task = std::make_unique<envs::FrontBandit>(fo);
    if (mo.conditioned)
      list.push_back(
          std::make_unique<envs::WeightConditioned>(std::move(task), std::vector<double>{}));
    else
      list.push_back(std::move(task));
  }
  return std::make_unique<MoPpoLag>(std::move(list), o, OnPolicyDualDefaults(), mo, seed);
}

// The rewards of the policy's mode, given the observation (1, and the weights if conditioned).
Point ModeRewards(MoPpoLag& t, double p, const std::vector<double>& obs_tail) {
  core::Vector<float> obs(1 + static_cast<int>(obs_tail.size())), a(1);
  obs(0) = 1;
  for (std::size_t i = 0; i < obs_tail.size(); ++i) obs(1 + i) = static_cast<float>(obs_tail[i]);
  t.Act(obs, a);
  Point r;
  envs::FrontBandit::Rewards(a(0), p, &r.r1, &r.r2);
  return r;
}

MultiObjectiveOptions Fixed(MultiObjectiveOptions::Scale scale) {
  MultiObjectiveOptions mo;
  mo.weights = {0.25, 0.75};
  mo.channel_scale = scale;
  return mo;
}

TEST(MoPpoLag, FixedWeightsReachTheClosedFormOptimumOfTheScalarisation) {
  for (double p : {2.0, 4.0}) {
    auto t = Make(p, Fixed(MultiObjectiveOptions::Scale::kNone), 1);
    t->Train(100000, nullptr);
    const Point got = ModeRewards(*t, p, {}), want = Optimum(0.25, 0.75, p);
    EXPECT_NEAR(got.r1, want.r1, 0.02) << "p = " << p;
    EXPECT_NEAR(got.r2, want.r2, 0.02) << "p = " << p;
  }
}

TEST(MoPpoLag, OnAFrontBulgingTowardsTheOriginTheScalarisationEndsAtAnEnd) {
  auto t = Make(0.5, Fixed(MultiObjectiveOptions::Scale::kNone), 1);
  t->Train(100000, nullptr);
  const Point got = ModeRewards(*t, 0.5, {});
  EXPECT_GT(got.r2, 0.999);  // w2 > w1: the end (0, 1)
  EXPECT_LT(got.r1, 0.01);
}

// The documented bias of per-rollout standardisation: A_i / std(A_i) keeps only the sign of
// r_i'(a) as the policy sharpens, so with w2 > w1 the policy runs to the end of the front where
// the scalarisation's optimum is at r2 = 0.949 (p = 2).
TEST(MoPpoLag, RolloutStandardisationOfEachChannelRunsToAnEndOfTheFront) {
  auto t = Make(2, Fixed(MultiObjectiveOptions::Scale::kRollout), 1);
  t->Train(100000, nullptr);
  EXPECT_GT(ModeRewards(*t, 2, {}).r2, 0.995);
}

// One weight-conditioned run: its policy at each weight of the 11-point grid against the closed
// form, and the hypervolume of the 11 learned points against that of the 11 optimal ones.
TEST(MoPpoLag, OneWeightConditionedRunLearnsTheWholeFront) {
  MultiObjectiveOptions mo;
  mo.conditioned = true;
  mo.channel_scale = MultiObjectiveOptions::Scale::kNone;
  auto t = Make(2, mo, 1);
  t->Train(300000, nullptr);
  std::vector<ObjectivePoint> learned, exact;
  for (const std::vector<double>& w : MoFrontWeights(2, 11)) {
    const Point got = ModeRewards(*t, 2, w), want = Optimum(w[0], w[1], 2);
    const double distance = std::hypot(got.r1 - want.r1, got.r2 - want.r2);
    // The ends need a = -1 or 1 exactly, the Gaussian's mode gets within a few hundredths.
    const bool end = w[0] == 0 || w[1] == 0;
    EXPECT_LT(distance, end ? 0.06 : 0.035) << "w = (" << w[0] << ", " << w[1] << ")";
    learned.push_back({got.r1, got.r2});
    exact.push_back({want.r1, want.r2});
  }
  const double hv = Hypervolume(learned, {0, 0}).value(), best = Hypervolume(exact, {0, 0}).value();
  EXPECT_GT(hv, 0.98 * best);
  EXPECT_LE(hv, M_PI / 4 + 1e-9);  // the whole quarter disc: no point beyond the true front
}

}  // namespace
}  // namespace tailsafe::algos
