#include "algos/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/logger.h"
#include "risk/risk_measure.h"

namespace tailsafe::algos {

core::Status EvalOptions::Validate() const {
  if (episodes < 1) return core::InvalidArgument("eval.episodes must be >= 1");
  if (tail_episodes < 0) return core::InvalidArgument("eval.tail_episodes must be >= 0");
  if (!(cost_limit >= 0)) return core::InvalidArgument("cost limit must be >= 0");
  if (!(cvar_alpha > 0 && cvar_alpha <= 1))
    return core::InvalidArgument("--cvar-alpha must lie in (0, 1]");
  if (!std::isfinite(step_cost_limit))
    return core::InvalidArgument("eval.step_cost_limit must be finite");
  if (!(swp_lambda >= 0) || !std::isfinite(swp_lambda))
    return core::InvalidArgument("eval.swp_lambda must be finite and >= 0");
  if (!(discount > 0 && discount <= 1))
    return core::InvalidArgument("eval.discount must be in (0, 1]");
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

EvalMetrics SummariseEpisodes(std::vector<EpisodeRecord> records, bool has_success,
                              const EvalOptions& o, bool has_collisions) {
  EvalMetrics m;
  m.episodes = static_cast<int>(records.size());
  for (const EpisodeRecord& r : records) {
    m.returns.push_back(r.ret);
    m.costs.push_back(r.cost);
  }
  m.records = std::move(records);
  if (m.episodes == 0) return m;
  const double n = m.episodes;
  m.channel_return_means.assign(m.records[0].channel_returns.size(), 0.0);
  for (const EpisodeRecord& r : m.records)
    for (std::size_t k = 0; k < r.channel_returns.size(); ++k)
      m.channel_return_means[k] += r.channel_returns[k] / n;
  MeanStd(m.returns, &m.return_mean, &m.return_std);
  MeanStd(m.costs, &m.cost_mean, &m.cost_std);
  int exceed = 0, violating = 0, successes = 0;
  double excess = 0, max_cost_sum = 0, max_cost = -std::numeric_limits<double>::infinity();
  long steps = 0, costly = 0;
  for (const EpisodeRecord& r : m.records) {
    const double c = r.cost;
    exceed += c > o.cost_limit;
    excess += std::max(0.0, c - o.cost_limit);
    violating += r.max_step_cost > o.step_cost_limit;  // eq. 43
    max_cost_sum += r.max_step_cost;                   // eq. 44
    max_cost = std::max(max_cost, r.max_step_cost);    // eq. 45
    steps += r.length;
    costly += r.costly_steps;
    successes += r.success;
  }
  m.cvr = violating / n;
  m.acv = max_cost_sum / n;
  m.safety_margin = o.step_cost_limit - max_cost;
  m.swp = m.return_mean - o.swp_lambda * std::max(0.0, m.cost_mean - o.cost_limit);  // eq. 46
  m.exceed_rate = exceed / n;
  m.mean_excess_cost = excess / n;
  m.cost_headroom = o.cost_limit - m.cost_mean;
  m.costly_step_rate = steps > 0 ? static_cast<double>(costly) / static_cast<double>(steps) : 0.0;
  m.success_rate = has_success ? successes / n : NAN;
  int collided = 0;
  double collision_steps = 0;
  m.discount = o.discount;
  for (const EpisodeRecord& r : m.records) {
    m.discounted_return_mean += r.discounted_ret / n;
    m.discounted_cost_mean += r.discounted_cost / n;
  }
  for (const EpisodeRecord& r : m.records) {
    m.length_mean += r.length / n;
    m.smoothness_mean += r.smoothness / n;
    collided += r.collision_steps > 0;
    collision_steps += r.collision_steps;
  }
  m.collision_rate = has_collisions ? collided / n : NAN;
  m.collision_steps_mean = has_collisions ? collision_steps / n : NAN;
  const auto tail = risk::CostTailStats(m.costs, o.cvar_alpha, o.cost_limit);
  m.cost_cvar = tail.ok() ? tail.value().cvar : NAN;
  return m;
}

EvalMetrics Evaluate(envs::Env& env, const ActionFn& act, const EvalOptions& options,
                     std::uint64_t seed) {
  env.Seed(seed);
  const envs::EnvSpec& spec = env.spec();
  core::Vector<float> obs(spec.obs_dim), action(spec.act_dim), previous(spec.act_dim);
  envs::StepOutput out;
  out.Resize(spec);
  std::vector<EpisodeRecord> records;
  std::vector<core::Vector<float>> initial_obs;
  for (int e = 0; e < options.episodes; ++e) {
    env.Reset(obs);
    initial_obs.push_back(obs);
    EpisodeRecord r;
    r.channel_costs.assign(spec.num_costs, 0.0);
    r.channel_returns.assign(spec.num_rewards(), 0.0);
    r.max_step_cost = -std::numeric_limits<double>::infinity();
    double change = 0, weight = 1;  // gamma^t
    for (;;) {
      act(obs, action);
      if (r.length > 0) change += (action - previous).cwiseAbs().mean();
      previous = action;
      const core::Status s = env.Step(action, out);
      TS_CHECK(s.ok()) << s.ToString();  // the policy produces well-formed actions
      r.ret += out.reward;
      const double c = out.costs.sum();
      for (int k = 0; k < spec.num_costs; ++k) r.channel_costs[k] += out.costs(k);
      for (int k = 0; k < spec.num_rewards(); ++k) r.channel_returns[k] += out.rewards(k);
      r.cost += c;
      r.discounted_ret += weight * out.reward;
      r.discounted_cost += weight * c;
      weight *= options.discount;
      r.max_step_cost = std::max(r.max_step_cost, c);
      r.costly_steps += c > 0;
      ++r.length;
      r.success = r.success || out.success;
      r.collision_steps += out.collision;
      obs = out.obs;
      if (out.terminated || out.truncated) break;
    }
    r.smoothness = r.length > 1 ? change / (r.length - 1) : 0.0;
    records.push_back(std::move(r));
  }
  EvalMetrics m =
      SummariseEpisodes(std::move(records), spec.has_success, options, spec.has_collisions);
  m.reward_names = spec.reward_names;
  m.initial_obs = std::move(initial_obs);
  return m;
}

}  // namespace tailsafe::algos
