// Short off-policy learning runs with a fixed seed: sac-lag and wcsac swing up Gymnasium's
// Pendulum-v1 (reward only: the constraint is slack, so this checks the SAC machinery) within a
// budget of seconds, far above the uniformly random policy. Skipped under the sanitizers.
#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "algos/evaluate.h"
#include "algos/off_policy.h"
#include "core/logger.h"
#include "envs/pendulum.h"
#include "tests/testing/constant_state_task.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::algos {
namespace {

EvalOptions TenEpisodes() {
  EvalOptions e;
  e.episodes = 10;
  return e;
}

// The uniformly random policy on the same evaluation stream.
double RandomReturn() {
  envs::Pendulum env({});
  core::Rng rng(99);
  return Evaluate(
             env,
             [&](const core::Vector<float>&, core::Vector<float>& a) {
               a(0) = static_cast<float>(rng.Uniform(-2, 2));
             },
             TenEpisodes(), 123)
      .return_mean;
}

double TrainedReturn(OffPolicyOptions o, std::int64_t steps) {
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i)
    list.push_back(std::make_unique<envs::Pendulum>(envs::PendulumOptions{}));
  OffPolicyTrainer trainer(std::move(list), o, 1);
  const TrainSummary s = trainer.Train(steps, nullptr);
  EXPECT_EQ(s.steps, steps);
  EXPECT_EQ(s.training_cost_total, 0.0);  // no angle cost configured
  EXPECT_EQ(s.lagrange_multiplier, 0.0) << "a slack constraint leaves lambda at 0";
  envs::Pendulum env({});
  return Evaluate(
             env,
             [&](const core::Vector<float>& obs, core::Vector<float>& a) { trainer.Act(obs, a); },
             TenEpisodes(), 123)
      .return_mean;
}

// A constraint that binds with a known optimum: a constant observation, reward a and cost
// (a + 1) / 2 per step for the action a in [-1, 1], 10 steps per episode (a time-limit
// truncation). Both are linear in a, so whatever the policy's spread, max E[sum r] s.t.
// E[sum c] <= d = 3 is reached at E[a] = 2 d / T - 1 = -0.4: the episode cost is d, the return
// -4 (unconstrained: cost 10, return 10).
constexpr int kLinearHorizon = 10;
std::unique_ptr<envs::Env> LinearCost() {
  return std::make_unique<testing::ConstantStateTask>("linear-cost", kLinearHorizon,
                                                      [](float a, core::Rng&) {
                                                        return std::pair{a, 0.5f * (a + 1.0f)};
                                                      });
}

// The mean episode cost of the last 100 training episodes of sac-lag on LinearCost at d = 3.
double LinearCostEpisodeCost(bool step_dual) {
  OffPolicyOptions o;
  EXPECT_TRUE(ConfigureOffPolicyAlgo("sac-lag", &o).ok());
  o.cost_limit = 3;
  o.buffer_size = 20000;
  o.steps_per_epoch = 250;  // a dual update every 25 episodes
  o.sac.step_dual = step_dual;
  if (step_dual) o.sac.lagrange.ascent.lr = 3e-4;  // the former per-gradient-step rate
  std::vector<std::unique_ptr<envs::Env>> list;
  list.push_back(LinearCost());
  OffPolicyTrainer trainer(std::move(list), o, 3);
  core::LoggerOptions lo;
  lo.console = core::ConsoleMode::kOff;
  core::Logger logger(lo);
  std::vector<double> costs;
  logger.SetRowExtender([&costs](core::LogRow* row) {
    for (const auto& [k, v] : *row)
      if (k == "cost_mean") costs.push_back(v);
  });
  trainer.Train(40000, &logger);
  double mean = 0;
  const int last = 40;  // epochs: 1000 episodes
  for (int i = static_cast<int>(costs.size()) - last; i < static_cast<int>(costs.size()); ++i)
    mean += costs[i] / last;
  std::printf("linear-cost, %s: lambda %.3f, episode cost of the last 1000 episodes %.3f\n",
              step_dual ? "per-step dual on d_step" : "episode-cost dual", trainer.multiplier(0),
              mean);
  return mean;
}

// sac-lag's multiplier, driven by the measured episode cost, meets the binding limit; the former
// per-step rule on the batch's Q_c against d_step does not (with a finite-horizon critic the
// replay average of the cost-to-go is about (T + 1) / 2 steps of cost, not the episode's T).
TEST(OffPolicyLearning, SacLagMeetsABindingEpisodeCostLimitAtItsKnownOptimum) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning runs are skipped under the sanitizers";
  const double episode = LinearCostEpisodeCost(false), step = LinearCostEpisodeCost(true);
  EXPECT_NEAR(episode, 3.0, 0.45);
  EXPECT_GT(step, 4.0);
}

TEST(OffPolicyLearning, SacLagSwingsUpThePendulum) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning runs are skipped under the sanitizers";
  OffPolicyOptions o;
  ASSERT_TRUE(ConfigureOffPolicyAlgo("sac-lag", &o).ok());
  o.buffer_size = 10000;
  const double random = RandomReturn(), trained = TrainedReturn(o, 8000);
  EXPECT_LT(random, -1000);
  EXPECT_GT(trained, -400) << "random " << random;
}

TEST(OffPolicyLearning, WcsacSwingsUpThePendulum) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning runs are skipped under the sanitizers";
  OffPolicyOptions o;
  ASSERT_TRUE(ConfigureOffPolicyAlgo("wcsac", &o).ok());
  o.buffer_size = 10000;
  // Fewer atoms and a smaller batch keep the quantile losses (O(N M B)) within seconds.
  o.sac.batch_size = 128;
  o.sac.num_quantiles = 10;
  o.sac.tqc_drop = 1;
  const double random = RandomReturn(), trained = TrainedReturn(o, 8000);
  EXPECT_GT(trained, -400) << "random " << random;
}

}  // namespace
}  // namespace tailsafe::algos
