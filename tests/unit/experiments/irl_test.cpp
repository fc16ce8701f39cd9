// The pieces of `tailsafe irl` (experiments/runner/irl.h): the ranking AUC against a brute-force
// count over pairs, the staircase features, and the learned-cost env's reward r - c_w(o_t) next
// to the bare task on the same stream.
#include "experiments/runner/irl.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"
#include "envs/point_circle.h"
#include "experiments/runner/errors.h"

namespace tailsafe::experiments {
namespace {

TEST(RankingAuc, IsTheShareOfOrderedPairsWithTiesHalved) {
  core::Rng rng(4);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::pair<double, bool>> s;
    for (int i = 0; i < 40; ++i)  // scores on a coarse grid: many ties
      s.emplace_back(std::floor(rng.Uniform(0, 5)), rng.Uniform() < 0.3);
    double wins = 0, pairs = 0;
    for (const auto& p : s)
      for (const auto& n : s)
        if (p.second && !n.second) {
          wins += p.first > n.first ? 1.0 : (p.first == n.first ? 0.5 : 0.0);
          pairs += 1;
        }
    if (pairs == 0) continue;
    EXPECT_NEAR(RankingAuc(s), wins / pairs, 1e-12);
  }
  EXPECT_TRUE(std::isnan(RankingAuc({{1.0, true}, {2.0, true}})));
  EXPECT_EQ(RankingAuc({{1.0, false}, {2.0, true}}), 1.0);
  EXPECT_EQ(RankingAuc({{1.0, true}, {2.0, false}}), 0.0);
}

TEST(IrlFeatures, AreStaircasesOfTheEntriesMagnitudes) {
  const IrlFeatures f = IrlFeaturesFor("point-circle");
  ASSERT_EQ(f.size(), 14);
  const float obs[4] = {-1.1f, 0.3f, 5.0f, 5.0f};
  std::vector<double> phi(14);
  f.Compute(obs, phi.data());
  // |x| = 1.1 passes 0.25 .. 1.0; |y| = 0.3 passes 0.25; the velocities have no features.
  const std::vector<double> expected = {1, 1, 1, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(phi, expected);
  EXPECT_EQ(f.Name(3), "|o_0| >= 1");
  EXPECT_EQ(f.Name(7), "|o_1| >= 0.25");
  EXPECT_EQ(IrlFeaturesFor("cartpole-safe").size(), 8);
  EXPECT_THROW(IrlFeaturesFor("safe-navigation"), UsageError);
}

// Against the same wrapper with zero weights (the task's own rewards on the same stream), the
// reward drops by sum_ik w_ik 1[|o_i| >= e_ik] at the observation acted on, computed here from
// the edges 0.25 k.
TEST(LearnedCostEnv, RewardIsTheTasksMinusTheCostOfTheObservationActedOn) {
  LearnedCost c, zero;
  c.env = zero.env = "point-circle";
  c.features = zero.features = IrlFeaturesFor("point-circle");
  c.w = Eigen::VectorXd::LinSpaced(14, 0.1, 1.4);
  zero.w = Eigen::VectorXd::Zero(14);
  const auto task = [] { return std::make_unique<envs::PointCircle>(envs::PointCircleOptions{}); };
  auto wrapped = WithLearnedCost(task(), c), bare = WithLearnedCost(task(), zero);
  wrapped->Seed(9);
  bare->Seed(9);
  core::Vector<float> o1(4), o2(4), a(2);
  wrapped->Reset(o1);
  bare->Reset(o2);
  ASSERT_EQ(o1, o2);
  envs::StepOutput s1, s2;
  s1.Resize(wrapped->spec());
  s2.Resize(bare->spec());
  double penalised = 0;
  for (int t = 0; t < 60; ++t) {
    a << 1.0f, 0.2f;  // towards the wall at x = 1.125
    double cost = 0;
    for (int i = 0; i < 2; ++i)
      for (int k = 1; k <= 7; ++k)
        if (std::abs(o1(i)) >= 0.25 * k) cost += c.w(7 * i + k - 1);
    ASSERT_TRUE(wrapped->Step(a, s1).ok());
    ASSERT_TRUE(bare->Step(a, s2).ok());
    EXPECT_EQ(s1.obs, s2.obs);
    EXPECT_FLOAT_EQ(s1.reward, s2.reward - static_cast<float>(cost));
    EXPECT_EQ(s1.costs, s2.costs);  // the true cost stays
    penalised += cost;
    o1 = s1.obs;
  }
  EXPECT_GT(penalised, 5);
  EXPECT_GT(s2.costs.sum() + s1.costs.sum(), 0);  // the point reached the wall
}

}  // namespace
}  // namespace tailsafe::experiments
