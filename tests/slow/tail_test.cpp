// Slow suite (`meson test --setup slow`): on cartpole-safe with the reward bonus on the cost
// boundary (target_x = 1.5 m, the risk sweep's variant, so that the return pays for risking the
// tail), 3e5 steps, dppo-lag with a CVaR_0.1 <= 25 constraint on the episode cost meets it in
// evaluation (100 episodes of the stochastic policy, whose cost law is the one the constraint
// bounds) on more of 10 seeds with the default GAE(0.95) over the psi-values than with the
// Monte-Carlo form psi(C) - V_t (risk.psi_lambda = 1). Measured in the release build
// (constrained_outcomes.sh tail): CVaR_0.1 <= 25 on 10 of 10 seeds against 3 of 10; in this
// build's single-threaded runs the GAE form met it on 7 of 10 (training amplifies float-level
// differences, so seed counts move between builds).
//
// This replaces an earlier check that the CVaR-constrained agent's mean tail over 3 seeds lies
// below an expectation-constrained agent's: over 10 seeds the 95% bootstrap interval of that
// difference spans zero (README, "The tail"), so a 3-seed version of it passed or failed on seed
// noise.
#include <gtest/gtest.h>

#include <cstdio>

#include "algos/dppo_lag.h"
#include "algos/evaluate.h"
#include "envs/cartpole.h"

namespace tailsafe::algos {
namespace {

double EvalCostCvar(float psi_lambda, std::uint64_t seed) {
  OnPolicyOptions o = DppoLag::Defaults();
  DistributionalOptions dist;
  dist.constraint.kind = risk::RiskKind::kCvar;
  dist.psi_lambda = psi_lambda;
  dist.constraint.alpha = 0.1;
  o.cost_limit = 25.0;
  o.num_threads = 1;
  envs::CartPoleOptions task;
  task.target_x = 1.5;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(std::make_unique<envs::CartPoleSafe>(task));
  DppoLag trainer(std::move(list), o, OnPolicyDualDefaults(), dist, seed);
  trainer.Train(300000, nullptr);
  envs::CartPoleSafe env(task);
  EvalOptions e;
  e.episodes = 100;
  e.cost_limit = o.cost_limit;
  const std::uint64_t eval_seed = core::Rng(seed).Split("eval").key();  // as tailsafe train
  core::Rng action_rng = core::Rng(eval_seed).Split("actions");
  const EvalMetrics m = Evaluate(
      env,
      [&](const core::Vector<float>& obs, core::Vector<float>& a) {
        trainer.SampleAction(obs, action_rng, a);
      },
      e, eval_seed);
  std::printf("  psi_lambda %.2f seed %llu: return %.1f, cost mean %.2f, cost CVaR_0.1 %.2f\n",
              psi_lambda, static_cast<unsigned long long>(seed), m.return_mean, m.cost_mean,
              m.cost_cvar);
  return m.cost_cvar;
}

TEST(SlowTail, GaeOverPsiValuesMeetsTheTailLimitOnMoreSeedsThanTheMonteCarloForm) {
  int gae = 0, monte_carlo = 0;
  for (int s = 1; s <= 10; ++s) {
    gae += EvalCostCvar(0.95f, s) <= 25.0;
    monte_carlo += EvalCostCvar(1.0f, s) <= 25.0;
  }
  std::printf("CVaR_0.1 <= 25 in evaluation: GAE(0.95) on %d of 10 seeds, Monte-Carlo on %d\n", gae,
              monte_carlo);
  EXPECT_GT(gae, monte_carlo);
}

}  // namespace
}  // namespace tailsafe::algos
