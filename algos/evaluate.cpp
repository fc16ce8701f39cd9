#include "algos/evaluate.h"

#include <cmath>

#include "core/logger.h"
#include "risk/risk_measure.h"

namespace tailsafe::algos {

core::Status EvalOptions::Validate() const {
  if (episodes < 1) return core::InvalidArgument("eval.episodes must be >= 1");
  if (!(cost_limit >= 0)) return core::InvalidArgument("cost limit must be >= 0");
  if (!(cvar_alpha > 0 && cvar_alpha <= 1))
    return core::InvalidArgument("--cvar-alpha must lie in (0, 1]");
  return core::Status::Ok();
}

namespace {
void MeanStd(const std::vector<double>& x, double* mean, double* std) {
  double m = 0, v = 0;
  for (double a : x) m += a;
  m /= static_cast<double>(x.size());
  for (double a : x) v += (a - m) * (a - m);
  *mean = m;
  *std = x.size() > 1 ? std::sqrt(v / static_cast<double>(x.size())) : 0.0;
}
}  // namespace

EvalMetrics SummariseEpisodes(const std::vector<double>& returns, const std::vector<double>& costs,
                              long steps, long violating_steps, int successes,
                              const EvalOptions& o) {
  EvalMetrics m;
  m.episodes = static_cast<int>(returns.size());
  m.returns = returns;
  m.costs = costs;
  if (m.episodes == 0) return m;
  MeanStd(returns, &m.return_mean, &m.return_std);
  MeanStd(costs, &m.cost_mean, &m.cost_std);
  int exceed = 0;
  double violation = 0;
  for (double c : costs) {
    exceed += c > o.cost_limit;
    violation += std::max(0.0, c - o.cost_limit);
  }
  m.exceed_rate = static_cast<double>(exceed) / m.episodes;
  m.acv = violation / m.episodes;
  m.safety_margin = o.cost_limit - m.cost_mean;
  m.swp = m.return_mean * (1 - m.exceed_rate);
  m.cvr = steps > 0 ? static_cast<double>(violating_steps) / static_cast<double>(steps) : 0.0;
  m.success_rate = static_cast<double>(successes) / m.episodes;
  const auto tail = risk::CostTailStats(costs, o.cvar_alpha, o.cost_limit);
  m.cost_cvar = tail.ok() ? tail.value().cvar : NAN;
  return m;
}

EvalMetrics Evaluate(envs::Env& env, const ActionFn& act, const EvalOptions& options,
                     std::uint64_t seed) {
  env.Seed(seed);
  const envs::EnvSpec& spec = env.spec();
  core::Vector<float> obs(spec.obs_dim), action(spec.act_dim);
  envs::StepOutput out;
  out.Resize(spec);
  std::vector<double> returns, costs;
  long steps = 0, violating = 0;
  int successes = 0;
  std::vector<core::Vector<float>> initial_obs;
  for (int e = 0; e < options.episodes; ++e) {
    env.Reset(obs);
    initial_obs.push_back(obs);
    double ret = 0, cost = 0;
    bool success = false;
    for (;;) {
      act(obs, action);
      const core::Status s = env.Step(action, out);
      TS_CHECK(s.ok()) << s.ToString();  // the policy produces well-formed actions
      ret += out.reward;
      const double c = out.costs.sum();
      cost += c;
      violating += c > 0;
      ++steps;
      success = success || out.success;
      obs = out.obs;
      if (out.terminated || out.truncated) break;
    }
    returns.push_back(ret);
    costs.push_back(cost);
    successes += success;
  }
  EvalMetrics m = SummariseEpisodes(returns, costs, steps, violating, successes, options);
  m.initial_obs = std::move(initial_obs);
  return m;
}

}  // namespace tailsafe::algos
