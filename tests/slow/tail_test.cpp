// Slow suite (`meson test --setup slow`): on cartpole-safe at an equal cost limit, the agent
// whose constraint is on CVaR_0.1 of the episode cost ends with a lower upper-tail CVaR_0.1 of
// episode cost than the agent constrained in expectation (both dppo-lag, same critics and
// budget), averaged over seeds. Evaluated with the stochastic policy, whose cost law is the one
// the constraints bound. The task is the sweep's variant (experiments/sweeps/risk_cartpole.ini):
// the reward bonus sits on the cost boundary (target_x = 1.5 m), so the return pays for risking
// the tail; with the default bonus at 2 m both agents end cost-free within 1e6 steps (measured),
// and the comparison says nothing. Same seeds, budget and evaluation protocol as the sweep's
// alpha = 0.1 and alpha = 1 rows. Measured with the episode-reference cost advantage
// (distributional.h): CVaR-constrained 5.0 / 0 / 0 over seeds 1-3 (mean 1.67) against 306.3 /
// 0 / 0 (mean 102.1) for the expectation-constrained agent. Two of the three seeds end cost-free
// either way, so the margin rests on seed 1, where the expectation-constrained agent takes the
// bonus and its tail and the CVaR-constrained one does not. (With the earlier per-state
// reference one CVaR-constrained seed also ended near 300 and the test passed or failed on
// float-level changes.) The expectation-constrained agent here is risk.constraint = mean; the
// sweep's alpha = 1 row is CVaR_1, the same advantage in exact arithmetic computed through the
// influence-function path, so the two runs differ by rounding only — and end at different tails
// (seed 1: 306.3 here, 45.8 in the sweep): training amplifies float-level differences, one more
// reason to read these comparisons over seeds.
#include <gtest/gtest.h>

#include <cstdio>

#include "algos/evaluate.h"
#include "algos/on_policy.h"
#include "envs/cartpole.h"

namespace tailsafe::algos {
namespace {

double EvalCostCvar(risk::RiskKind constraint, std::uint64_t seed) {
  OnPolicyOptions o;
  EXPECT_TRUE(ConfigureOnPolicyAlgo("dppo-lag", &o).ok());
  o.dist.constraint.kind = constraint;
  o.dist.constraint.alpha = 0.1;
  o.cost_limit = 25.0;
  o.num_threads = 1;
  envs::CartPoleOptions task;
  task.target_x = 1.5;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(std::make_unique<envs::CartPoleSafe>(task));
  OnPolicyTrainer trainer(std::move(list), o, seed);
  trainer.Train(300000, nullptr);
  envs::CartPoleSafe env(task);
  EvalOptions e;
  e.episodes = 100;
  e.cost_limit = o.cost_limit;
  const std::uint64_t eval_seed = core::Rng(seed).Split("eval").key();  // as tailsafe train
  core::Rng action_rng = core::Rng(eval_seed).Split("actions");
  const EvalMetrics m = Evaluate(
      env, [&](const core::Vector<float>& obs, core::Vector<float>& a) { trainer.SampleAction(obs, action_rng, a); },
      e, eval_seed);
  std::printf("  %s seed %llu: return %.1f, cost mean %.2f, cost CVaR_0.1 %.2f\n",
              risk::RiskKindName(constraint), static_cast<unsigned long long>(seed), m.return_mean, m.cost_mean,
              m.cost_cvar);
  return m.cost_cvar;
}

TEST(SlowTail, CvarConstraintLowersTheCostTailAgainstTheExpectationConstraint) {
  const int seeds = 3;
  double cvar_agent = 0, mean_agent = 0;
  for (int s = 1; s <= seeds; ++s) {
    cvar_agent += EvalCostCvar(risk::RiskKind::kCvar, s) / seeds;
    mean_agent += EvalCostCvar(risk::RiskKind::kExpectation, s) / seeds;
  }
  std::printf("mean over %d seeds of the evaluation CVaR_0.1 of episode cost: CVaR-constrained %.2f, "
              "expectation-constrained %.2f\n", seeds, cvar_agent, mean_agent);
  EXPECT_LT(cvar_agent, mean_agent);
}

}  // namespace
}  // namespace tailsafe::algos
