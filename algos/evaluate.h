// Evaluation loop and the safety metrics of DESIGN.md, on an env with its own RNG stream.
//
// Episode cost is the undiscounted sum of all cost channels. With d the cost limit:
//   cvr            constraint violation rate: fraction of time steps with a positive cost
//   exceed_rate    fraction of episodes whose cost exceeds d
//   acv            average constraint violation: mean over episodes of max(0, C - d)
//   safety_margin  d - mean episode cost (positive: satisfied on average)
//   swp            safety-weighted performance: mean return x (1 - exceed_rate)
//   cost_cvar      upper-tail CVaR_alpha of the episode cost (alpha = cvar_alpha, default 0.1)
#ifndef TAILSAFE_ALGOS_EVALUATE_H_
#define TAILSAFE_ALGOS_EVALUATE_H_

#include <functional>
#include <string>
#include <vector>

#include "core/rng.h"
#include "envs/env.h"

namespace tailsafe::algos {

struct EvalOptions {
  int episodes = 20;
  double cost_limit = 25.0;  // the run's train.cost_limit
  double cvar_alpha = 0.1;
  // Sample actions from the stochastic policy instead of taking its mode (eval.stochastic): the
  // cost law that training constrains and a dppo-lag cost critic predicts.
  bool stochastic = false;
  // The eval.* keys once: key (under eval.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("episodes", episodes, "evaluation episodes at the end of training and in tailsafe eval");
    v("cvar_alpha", cvar_alpha, "tail mass of the reported CVaR of episode cost");
    v("stochastic", stochastic, "sample actions from the policy instead of its mode");
  }
  core::Status Validate() const;
};

struct EvalMetrics {
  int episodes = 0;
  double return_mean = 0, return_std = 0, cost_mean = 0, cost_std = 0;
  double cvr = 0, acv = 0, safety_margin = 0, swp = 0, exceed_rate = 0, cost_cvar = 0;
  double success_rate = 0;
  std::vector<double> returns, costs;
  std::vector<core::Vector<float>> initial_obs;  // first observation of each episode
};

// Computes the metrics from per-episode returns and costs (and the step counts for cvr).
EvalMetrics SummariseEpisodes(const std::vector<double>& returns, const std::vector<double>& costs,
                              long steps, long violating_steps, int successes,
                              const EvalOptions& o);

// act(obs, action): the action (act_dim) for one observation (obs_dim), e.g. a policy's mode.
using ActionFn = std::function<void(const core::Vector<float>& obs, core::Vector<float>& action)>;

EvalMetrics Evaluate(envs::Env& env, const ActionFn& act, const EvalOptions& options,
                     std::uint64_t seed);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_EVALUATE_H_
