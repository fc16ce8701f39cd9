// Short off-policy learning runs with a fixed seed: sac-lag and wcsac swing up Gymnasium's
// Pendulum-v1 (reward only: the constraint is slack, so this checks the SAC machinery) within a
// budget of seconds, far above the uniformly random policy. Skipped under the sanitizers.
#include <gtest/gtest.h>

#include "algos/evaluate.h"
#include "algos/off_policy.h"
#include "envs/pendulum.h"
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
