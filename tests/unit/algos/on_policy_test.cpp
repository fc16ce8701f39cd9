// The on-policy trainer's constraint bookkeeping, on a task whose costs are known exactly: each
// cost channel's multiplier sees its own episode cost, the multipliers are updated before the
// policy step that uses them, the episode length is the true one, and an epoch in which no
// episode ended leaves the multipliers as they were.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "algos/dppo_lag.h"
#include "algos/ppo.h"
#include "algos/ppo_lagrangian.h"
#include "core/logger.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::algos {
namespace {

// Constant observation, two actions; action 1 earns reward 1 and costs 1 on channel 0 (channel 1
// never costs; with paid = false neither does channel 0); episodes end at the time limit of
// `length` steps.
class TwoChannelTask final : public envs::Env {
 public:
  explicit TwoChannelTask(int length, bool paid = true) : Env(Spec(length), {}), paid_(paid) {}

 protected:
  void DoReset(core::VectorRef<float> obs) override { obs(0) = 1.0f; }
  bool DoStep(const float* action, envs::StepOutput& out) override {
    const bool one = action[0] > 0.5f;
    out.obs(0) = 1.0f;
    out.reward = one ? 1.0f : 0.0f;
    out.costs(0) = one && paid_ ? 1.0f : 0.0f;
    out.costs(1) = 0.0f;
    return true;
  }

 private:
  bool paid_;
  static envs::EnvSpec Spec(int length) {
    envs::EnvSpec spec;
    spec.name = "two-channel";
    spec.obs_dim = 1;
    spec.act_dim = 1;
    spec.num_actions = 2;
    spec.num_costs = 2;
    spec.cost_names = {"paid", "free"};
    spec.max_episode_steps = length;
    spec.dt = 1;
    return spec;
  }
};

// Plain projected ascent lambda <- max(0, lambda + lr (J_c - d)) from lambda_0, on the raw
// violation and without a cap (the hand-computed multipliers below).
DualOptions PlainAscent(double lr, double lambda_0) {
  DualOptions dual;
  dual.violation.scale_free = false;
  dual.ascent.max = 1e6;
  dual.method = DualMethod::kAscent;
  dual.ascent.adam = false;
  dual.ascent.init = lambda_0;
  dual.ascent.lr = lr;
  return dual;
}

// o with the limit, raw observations, one thread; and its envs.
std::vector<std::unique_ptr<envs::Env>> Setup(OnPolicyOptions& o, int length, double limit,
                                              bool paid, bool zero_cost_free) {
  o.zero_cost_free_advantages = zero_cost_free;
  o.cost_limit = limit;
  o.normalize_obs = false;
  o.num_threads = 1;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i)
    list.push_back(std::make_unique<TwoChannelTask>(length, paid));
  return list;
}

// ppo-lag with plain ascent.
PpoLagrangian MakeTrainer(int length, double limit, double lr, double lambda_0 = 0,
                          bool paid = true, bool zero_cost_free = false) {
  OnPolicyOptions o;
  o.anneal_lr = true;  // checked in EpisodeLengthIs...; the other checks sit in the first epoch
  auto envs = Setup(o, length, limit, paid, zero_cost_free);
  return PpoLagrangian(std::move(envs), o, PlainAscent(lr, lambda_0), 4);
}

// dppo-lag (CVaR_0.1 constraint, its default) with the multiplier held at lambda_0: its cost
// advantages are the risk advantages of distributional.h, which replace the ordinary ones.
DppoLag MakeDppoTrainer(int length, double limit, double lambda_0, bool paid, bool zero_cost_free) {
  OnPolicyOptions o = DppoLag::Defaults();
  auto envs = Setup(o, length, limit, paid, zero_cost_free);
  return DppoLag(std::move(envs), o, PlainAscent(1e-9, lambda_0), DistributionalOptions{}, 4);
}

double ProbabilityOfActionOne(OnPolicyTrainer& trainer) {
  auto ws = trainer.policy().MakeWorkspace(1);
  trainer.policy().Forward(trainer.policy_params().data(), core::Matrix<float>::Ones(1, 1), ws);
  return std::exp(ws.dist(1, 0));
}

// On the cost-free task: a trainer whose multiplier is held at 50 learns the rewarding action as
// fast as one at lambda = 0.
void ExpectTheHeldMultiplierLeavesTheRewardStep(PpoLagrangian& free, PpoLagrangian& held) {
  free.Train(8 * 2048, nullptr);
  held.Train(8 * 2048, nullptr);
  ASSERT_NEAR(held.multiplier(0), 50.0, 1e-3);
  const double p_free = ProbabilityOfActionOne(free), p_held = ProbabilityOfActionOne(held);
  EXPECT_GT(p_free, 0.9);
  EXPECT_NEAR(p_held, p_free, 0.02) << "lambda = 0: " << p_free;
}

TEST(OnPolicyTrainer, EachCostChannelsMultiplierSeesItsOwnEpisodeCost) {
  // 10-step episodes, d = 2, the initial policy near 50/50: J_c,0 ~ 5, J_c,1 = 0. One epoch
  // (2048 steps, 204 episodes) of ascent with lr 1: lambda_0 = J_c,0 - 2, lambda_1 = max(0, -2).
  PpoLagrangian trainer = MakeTrainer(10, 2.0, 1.0);
  trainer.Train(1, nullptr);
  EXPECT_NEAR(trainer.multiplier(0), 3.0, 0.5);
  EXPECT_EQ(trainer.multiplier(1), 0.0) << "channel 1 never costs; the summed cost would give ~3";
}

TEST(OnPolicyTrainer, TheFirstPolicyStepAlreadyUsesTheFreshMultiplier) {
  // One-step episodes, d = 0.1: J_c ~ 0.5, so lambda = 100 (0.5 - 0.1) = 40 before the first
  // policy step, whose Lagrangian advantage (A_r - 40 A_c) / 41 then favours action 0 (A_r = A_c
  // here). With the multiplier updated after the step, the first step sees lambda = 0 and moves
  // towards the rewarding action 1.
  PpoLagrangian trainer = MakeTrainer(1, 0.1, 100.0);
  const double before = ProbabilityOfActionOne(trainer);
  trainer.Train(1, nullptr);
  EXPECT_GT(trainer.multiplier(0), 30.0);
  EXPECT_LT(ProbabilityOfActionOne(trainer), before - 0.05);
}

TEST(OnPolicyTrainer, EpisodeLengthIsTheTrueOneAndEpochsWithoutEndingsLeaveTheMultipliers) {
  // 1000-step episodes on 4 envs x 512 steps: no episode ends in epochs 1 and 3, four end (each
  // of length 1000) in epoch 2. The old estimate rollout size / finished episodes gave 512.
  PpoLagrangian trainer = MakeTrainer(1000, 100.0, 0.01);
  std::vector<core::LogRow> rows;
  core::LoggerOptions lo;
  lo.console = core::ConsoleMode::kOff;
  core::Logger logger(lo);
  logger.SetRowExtender([&rows](core::LogRow* row) { rows.push_back(*row); });
  trainer.Train(3 * 2048, &logger);
  ASSERT_EQ(rows.size(), 3u);
  auto get = [&](int epoch, const std::string& key) {
    for (const auto& [k, v] : rows[epoch])
      if (k == key) return v;
    ADD_FAILURE() << "no column " << key;
    return static_cast<double>(NAN);
  };
  EXPECT_EQ(get(0, "episodes"), 0);
  EXPECT_EQ(get(0, "lagrange_multiplier"), 0.0) << "no episode ended: no update";
  EXPECT_EQ(get(1, "episodes"), 4);
  EXPECT_EQ(get(1, "episode_length"), 1000);
  const double lambda_0 = get(1, "lagrange_multiplier"), lambda_1 = get(1, "lagrange_multiplier_1");
  // J_c,0 ~ 500 (about half of 1000 steps costly) against d = 100: lr 0.01 (J_c - d) ~ 4.
  EXPECT_GT(lambda_0, 2.0);
  EXPECT_EQ(lambda_1, 0.0);
  EXPECT_EQ(get(2, "episodes"), 0);
  EXPECT_EQ(get(2, "lagrange_multiplier"), lambda_0)
      << "no new error, no second step on the old one";
  EXPECT_EQ(get(2, "episode_length"), 1000);
  // Linear annealing over the 3 epochs of this call (CleanRL: 1 - (i - 1) / n for i = 1..n).
  EXPECT_DOUBLE_EQ(get(0, "lr_scale"), 1.0);
  EXPECT_DOUBLE_EQ(get(1, "lr_scale"), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(get(2, "lr_scale"), 1.0 / 3.0);
}

TEST(OnPolicyTrainer, ARolloutWithoutCostLeavesThePolicyStepToTheReward) {
  // Nothing ever costs, yet the multipliers sit at 50 (lr 1e-9 keeps them there): the cost
  // advantages are then only the cost critics' temporal differences, which standardisation
  // would blow up to unit variance and weigh 50 / 51 against the reward. Zeroed, the step is the
  // reward's alone, divided by 51, which Adam's scale invariance all but undoes: the policy
  // learns the rewarding action as fast as with lambda = 0.
  if (testing::UnderSanitizer()) GTEST_SKIP() << "16 training epochs: too slow at -O0 with ASan";
  PpoLagrangian free = MakeTrainer(10, 1.0, 1e-9, 0.0, false, true);
  PpoLagrangian held = MakeTrainer(10, 1.0, 1e-9, 50.0, false, true);
  ExpectTheHeldMultiplierLeavesTheRewardStep(free, held);
}

TEST(OnPolicyTrainer, DppoLagZeroesTheRiskAdvantagesOfACostFreeRollout) {
  // The same for dppo-lag, whose risk advantages replace the ordinary cost advantages after the
  // base's step: algo.zero_cost_free_advantages must act on those (it once acted on the GAE
  // advantages that were then overwritten, so the option did nothing for dppo-lag).
  if (testing::UnderSanitizer()) GTEST_SKIP() << "16 training epochs: too slow at -O0 with ASan";
  DppoLag free = MakeDppoTrainer(10, 1.0, 0.0, false, true);
  DppoLag held = MakeDppoTrainer(10, 1.0, 50.0, false, true);
  ExpectTheHeldMultiplierLeavesTheRewardStep(free, held);
}

TEST(OnPolicyTrainer, PpoWithoutCostCriticsLearnsThePolicyOfPpoLagAtLambdaZero) {
  // ppo fits no cost critics; its loss never had a cost term. Its policy must be bit for bit the
  // one of ppo-lag with the multiplier held at 0 (a limit never reached), which
  // fits both cost critics: the critics draw from their own random streams and a zero multiplier
  // leaves the advantages as they are.
  OnPolicyOptions o;
  auto envs = algos::Setup(o, 10, 1e9, true, false);
  OnPolicyOptions o_lag = o;
  auto lag_envs = algos::Setup(o_lag, 10, 1e9, true, false);
  Ppo ppo(std::move(envs), o, 4);
  PpoLagrangian lag(std::move(lag_envs), o_lag, PlainAscent(1e-3, 0.0), 4);
  const int steps = (testing::UnderSanitizer() ? 1 : 3) * o.num_envs * o.steps_per_env;
  ppo.Train(steps, nullptr);
  lag.Train(steps, nullptr);
  EXPECT_EQ(ppo.num_costs(), 0);
  EXPECT_EQ(lag.num_costs(), 2);
  ASSERT_EQ(lag.multiplier(0), 0.0);
  ASSERT_EQ(ppo.policy_params().size(), lag.policy_params().size());
  EXPECT_TRUE(ppo.policy_params() == lag.policy_params());
}

}  // namespace
}  // namespace tailsafe::algos
