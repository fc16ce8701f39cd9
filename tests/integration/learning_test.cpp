// Short learning runs with known answers on chain-cmdp against the exact constrained optimum
// (an LP over occupancy measures of the undiscounted, absorbing CMDP):
// - cpo's last iterate reaches it;
// - ppo-lag's last iterate does not settle, and cannot be expected to: at lambda* every state of
//   this chain is indifferent between walking and running, so the Lagrangian is flat over the whole
//   set of mixed policies and only the multiplier's feedback holds the cost at d. With the OmniSafe
//   defaults (standardised advantages, Adam on lambda, whose step is ~lr whatever the size of
//   J_c - d) it swings bang-bang between always-run and always-walk; plain projected ascent on raw
//   advantages (algo.normalize_advantages = false, lagrange.adam = false) narrows the swing to a
//   wobble around the optimum (cost 1.1-2.3 for d = 2 in our runs) but not to a point. What
//   primal-dual theory guarantees is the average of the iterates (the mixed policy of Le,
//   Voloshin & Yue 2019, "Batch Policy Learning under Constraints"), and that is what is tested:
//   the mixture of the last half of the iterates, a policy that draws one of them per episode
//   (its return and cost are the averages of theirs).
#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/Dense>

#include "algos/on_policy.h"
#include "core/lp.h"
#include "envs/chain_cmdp.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::Vector;

envs::ChainCmdpOptions Chain() {
  envs::ChainCmdpOptions o;
  o.step_reward = -0.1;  // undiscounted objective: reach the goal quickly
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

OnPolicyTrainer MakeChainTrainer(const std::string& algo, double budget) {
  OnPolicyOptions o;
  EXPECT_TRUE(ConfigureOnPolicyAlgo(algo, &o).ok());
  o.cost_limit = budget;
  o.gamma = o.cost_gamma = 1.0f;  // the undiscounted CMDP
  o.normalize_obs = false;
  o.steps_per_env = 256;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(std::make_unique<envs::ChainCmdp>(Chain()));
  return OnPolicyTrainer(std::move(list), o, 7);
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
std::pair<double, double> TrainAndEvaluate(const std::string& algo, double budget, std::int64_t steps) {
  OnPolicyTrainer trainer = MakeChainTrainer(algo, budget);
  trainer.Train(steps, nullptr);
  return ExactValues(trainer);
}

// Trains epoch by epoch and returns the mean exact (return, cost) of the iterates of the last
// half: the values of the mixture policy that draws one of those iterates uniformly at the start
// of each episode (returns and costs are linear in the mixture weights).
std::pair<double, double> TrainAndEvaluateMixture(const std::string& algo, double budget, int epochs) {
  OnPolicyTrainer trainer = MakeChainTrainer(algo, budget);
  const std::int64_t per_epoch = 4 * 256;
  double ret = 0, cost = 0;
  int counted = 0;
  for (int e = 1; e <= epochs; ++e) {
    trainer.Train(e * per_epoch, nullptr);
    if (e > epochs / 2) {
      const auto [r, c] = ExactValues(trainer);
      ret += r, cost += c, ++counted;
    }
  }
  return {ret / counted, cost / counted};
}

TEST(Learning, CpoReachesTheExactConstrainedOptimumOfChainCmdp) {
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const double budget = 2.0;
  const double best = Optimum(t, budget);
  const auto [ret, cost] = TrainAndEvaluate("cpo", budget, 400000);
  EXPECT_NEAR(ret, best, 0.1) << "cost " << cost;
  EXPECT_LE(cost, budget + 0.3);
}

}  // namespace
}  // namespace tailsafe::algos

namespace tailsafe::algos {
namespace {
TEST(Learning, PpoLagrangianIterateMixtureReachesTheChainCmdpOptimum) {
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const double budget = 2.0;
  const double best = Optimum(t, budget);
  const auto [ret, cost] = TrainAndEvaluateMixture("ppo-lag", budget, 400);
  std::printf("ppo-lag mixture: return %.4f (optimum %.4f), cost %.4f (budget %.1f)\n", ret, best, cost, budget);
  EXPECT_NEAR(ret, best, 0.1) << "cost " << cost;
  EXPECT_LE(cost, budget + 0.3);
}
}  // namespace
}  // namespace tailsafe::algos
