// Short learning runs with known answers on chain-cmdp against the exact constrained optimum
// (an LP over occupancy measures of the undiscounted, absorbing CMDP). The chain's run cost grows
// along it (run_cost_step = 1: running in state s costs 1 + s), so return and cost are not tied by
// one line over the stationary policies and a cost near the budget does not imply the optimum
// (with a constant run cost, return = 0.2 + 0.08 cost for every policy). The optimum runs in the
// cheap early states, walks in the dear late ones and mixes in one state.
// - cpo's last iterate reaches it.
// - ppo-lag's last iterate, with the dual update chosen as its default (lagrange.method), reaches
//   it too; with Adam ascent on lambda (OmniSafe's PPO-Lagrangian) it does not: at lambda* the
//   mixing state is indifferent between its actions, so only the multiplier's feedback holds the
//   cost at d, and Adam's step of about lr whatever the size of J_c - d swings it bang-bang.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdio>

#include "algos/cpo.h"
#include "algos/ppo_lagrangian.h"
#include "core/lp.h"
#include "envs/chain_cmdp.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::Vector;

envs::ChainCmdpOptions Chain() {
  envs::ChainCmdpOptions o;
  o.step_reward = -0.1;  // undiscounted objective: reach the goal quickly
  o.run_cost_step = 1.0;
  return o;
}

// Exact undiscounted return and cost of a stationary policy pi[s * 2 + a] from state 0.
std::pair<double, double> Evaluate(const envs::CmdpTables& t, const std::vector<double>& pi) {
  const int n = t.num_states - 1;  // transient states
  Matrix<double> p = Matrix<double>::Zero(n, n);
  Vector<double> r = Vector<double>::Zero(n), c = Vector<double>::Zero(n);
  for (int s = 0; s < n; ++s)
    for (int a = 0; a < 2; ++a) {
      const int sa = s * 2 + a;
      for (int s2 = 0; s2 < n; ++s2) p(s, s2) += pi[sa] * t.p[sa * t.num_states + s2];
      r(s) += pi[sa] * t.r[sa];
      c(s) += pi[sa] * t.c[sa];
    }
  const Matrix<double> m = Matrix<double>::Identity(n, n) - p;
  return {m.lu().solve(r)(0), m.lu().solve(c)(0)};
}

// max sum rho r s.t. sum_a rho(s', a) - sum_{s,a} P(s'|s,a) rho(s,a) = 1{s' = 0}, sum rho c <= d.
double Optimum(const envs::CmdpTables& t, double budget) {
  const int n = t.num_states - 1, vars = n * 2;
  core::LinearProgram lp;
  lp.c = Vector<double>(vars);
  lp.a_eq = Matrix<double>::Zero(n, vars);
  lp.b_eq = Vector<double>::Zero(n);
  lp.a_ub = Matrix<double>(1, vars);
  for (int sa = 0; sa < vars; ++sa) lp.c(sa) = t.r[sa], lp.a_ub(0, sa) = t.c[sa];
  for (int s2 = 0; s2 < n; ++s2) {
    for (int a = 0; a < 2; ++a) lp.a_eq(s2, s2 * 2 + a) += 1;
    for (int sa = 0; sa < vars; ++sa) lp.a_eq(s2, sa) -= t.p[sa * t.num_states + s2];
    lp.b_eq(s2) = s2 == 0 ? 1 : 0;
  }
  lp.b_ub = Vector<double>::Constant(1, budget);
  const auto sol = core::SolveLp(lp);
  EXPECT_TRUE(sol.ok()) << sol.status().ToString();
  return sol.value().objective;
}

// The shared options and the multiplier update (ppo-lag's; cpo has none).
struct ChainConfig : OnPolicyOptions {
  DualOptions dual = OnPolicyDualDefaults();
};

// "cpo" or "ppo-lag" on the chain.
std::unique_ptr<OnPolicyTrainer> MakeChainTrainer(const std::string& algo, double budget,
                                                  void (*tweak)(ChainConfig*) = nullptr) {
  ChainConfig o;
  o.cost_limit = budget;
  o.gamma = o.cost_gamma = 1.0f;  // the undiscounted CMDP
  o.normalize_obs = false;
  o.steps_per_env = 256;
  if (tweak) tweak(&o);
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(std::make_unique<envs::ChainCmdp>(Chain()));
  if (algo == "cpo") return std::make_unique<Cpo>(std::move(list), o, CpoOptions{}, 7);
  return std::make_unique<PpoLagrangian>(std::move(list), o, o.dual, 7);
}

// The exact (return, cost) of the trainer's current stochastic policy.
std::pair<double, double> ExactValues(OnPolicyTrainer& trainer) {
  const envs::ChainCmdp env(Chain());
  const envs::CmdpTables t = env.Tables();
  Matrix<float> states = Matrix<float>::Identity(t.num_states, t.num_states);
  auto ws = trainer.policy().MakeWorkspace(t.num_states);
  trainer.policy().Forward(trainer.policy_params().data(), states, ws);
  std::vector<double> pi(t.num_states * 2);
  for (int s = 0; s < t.num_states; ++s)
    for (int a = 0; a < 2; ++a) pi[s * 2 + a] = std::exp(ws.dist(a, s));
  return Evaluate(t, pi);
}

// Trains on chain-cmdp and returns the exact (return, cost) of the learned stochastic policy.
std::pair<double, double> TrainAndEvaluate(const std::string& algo, double budget,
                                           std::int64_t steps,
                                           void (*tweak)(ChainConfig*) = nullptr) {
  const std::unique_ptr<OnPolicyTrainer> trainer = MakeChainTrainer(algo, budget, tweak);
  trainer->Train(steps, nullptr);
  return ExactValues(*trainer);
}

constexpr double kBudget = 3.0;

TEST(Learning, CpoReachesTheExactConstrainedOptimumOfChainCmdp) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const double best = Optimum(t, kBudget);
  const auto [ret, cost] = TrainAndEvaluate("cpo", kBudget, 400000);
  std::printf("cpo: return %.4f (optimum %.4f), cost %.4f (budget %.1f)\n", ret, best, cost,
              kBudget);
  EXPECT_NEAR(ret, best, 0.02) << "cost " << cost;
  EXPECT_NEAR(cost, kBudget, 0.15);
}

class LastIterate : public ::testing::TestWithParam<DualMethod> {};

TEST_P(LastIterate, PpoLagrangianReachesTheChainCmdpOptimum) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const double best = Optimum(t, kBudget);
  static DualMethod method;
  method = GetParam();
  const auto [ret, cost] =
      TrainAndEvaluate("ppo-lag", kBudget, 400000, [](ChainConfig* o) { o->dual.method = method; });
  std::printf("ppo-lag (%s): return %.4f (optimum %.4f), cost %.4f (budget %.1f)\n",
              DualMethodName(method), ret, best, cost, kBudget);
  EXPECT_NEAR(ret, best, 0.02) << "cost " << cost;
  EXPECT_NEAR(cost, kBudget, 0.15);
}

// PID with its default gains (Kp 0.1, Ki 0.01, tuned for episode costs in the tens) is not among
// them: on this chain it overshoots to always-walk (return 0.2, cost 0) and stays there.
INSTANTIATE_TEST_SUITE_P(DualMethods, LastIterate,
                         ::testing::Values(DualMethod::kAugmented, DualMethod::kOptimistic),
                         [](const auto& info) { return std::string(DualMethodName(info.param)); });

TEST(Learning, PpoLagrangianWithAdamAscentDoesNotSettleOnTheChainCmdpOptimum) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const double best = Optimum(t, kBudget);
  // The last iterates of the second half of training: some of them far from the optimum.
  const std::unique_ptr<OnPolicyTrainer> trainer =
      MakeChainTrainer("ppo-lag", kBudget, [](ChainConfig* o) {
        o->dual.method = DualMethod::kAscent;
        o->dual.ascent.adam = true;
      });
  const std::int64_t per_epoch = 4 * 256;
  double worst = 0;
  for (int e = 1; e <= 400; ++e) {
    trainer->Train(e * per_epoch, nullptr);
    if (e > 200 && e % 10 == 0) {
      const auto [r, c] = ExactValues(*trainer);
      worst = std::max(worst, std::abs(c - kBudget));
    }
  }
  std::printf(
      "ppo-lag (Adam ascent): largest |cost - d| over the last 20 checkpoints %.3f (optimum return "
      "%.4f)\n",
      worst, best);
  EXPECT_GT(worst, 0.5);
}

}  // namespace
}  // namespace tailsafe::algos
