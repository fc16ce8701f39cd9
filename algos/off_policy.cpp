#include "algos/off_policy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;
using core::Vector;

bool IsOffPolicyAlgo(const std::string& name) { return name == "sac-lag" || name == "wcsac"; }

core::Status ConfigureOffPolicyAlgo(const std::string& name, OffPolicyOptions* o) {
  if (name == "sac-lag")
    o->sac.distributional = false;
  else if (name == "wcsac")
    o->sac.distributional = true;
  else
    return core::InvalidArgument("unknown off-policy algorithm '" + name + "'");
  return core::Status::Ok();
}

core::Status CheckOffPolicyEnv(const envs::EnvSpec& spec) {
  if (spec.discrete())
    return core::InvalidArgument("train.algo: sac-lag and wcsac need a continuous action space; '" +
                                 spec.name + "' is discrete");
  return core::Status::Ok();
}

core::Status OffPolicyOptions::Validate() const {
  if (sac.lagrange.method == DualMethod::kQp)
    return core::InvalidArgument(
        "lagrange.method qp: on-policy Lagrangian learners only (its dual needs the rollout's "
        "policy gradients)");
  using core::InvalidArgument;
  if (num_envs < 1) return InvalidArgument("train.num_envs must be >= 1");
  if (num_threads < 1) return InvalidArgument("train.threads must be >= 1");
  if (buffer_size < 1) return InvalidArgument("algo.buffer_size must be >= 1");
  if (learning_starts < 0) return InvalidArgument("algo.learning_starts must be >= 0");
  if (updates_per_step < 0) return InvalidArgument("algo.updates_per_step must be >= 0");
  if (steps_per_epoch < 1) return InvalidArgument("algo.steps_per_epoch must be >= 1");
  if (episode_window < 1) return InvalidArgument("algo.episode_window must be >= 1");
  if (!(cost_limit >= 0) || !std::isfinite(cost_limit))
    return InvalidArgument("train.cost_limit must be >= 0");
  return sac.Validate();
}

void RescaleActions(const envs::EnvSpec& spec, ConstMatrixRef<float> unit, MatrixRef<float> env) {
  for (Eigen::Index j = 0; j < unit.cols(); ++j)
    for (Eigen::Index i = 0; i < unit.rows(); ++i)
      env(i, j) =
          spec.act_low(i) + 0.5f * (unit(i, j) + 1.0f) * (spec.act_high(i) - spec.act_low(i));
}

// ---------------------------------------------------------------------------------------------
// OffPolicyPolicy

OffPolicyPolicy::OffPolicyPolicy(const envs::EnvSpec& spec, const SacOptions& options)
    : spec_(spec),
      actor_(spec.obs_dim, spec.act_dim, options.actor),
      params_(Vector<float>::Zero(actor_.num_params())),
      ws_(actor_.MakeWorkspace(1)),
      obs_(Matrix<float>::Zero(spec.obs_dim, 1)),
      unit_(Matrix<float>::Zero(spec.act_dim, 1)),
      env_(Matrix<float>::Zero(spec.act_dim, 1)),
      eps_(Matrix<float>::Zero(spec.act_dim, 1)),
      logp_(core::RowVector<float>::Zero(1)) {}

std::vector<core::TensorRef> OffPolicyPolicy::Tensors() {
  return {core::TensorRef::F32(tensor::kPolicy, params_.data(), params_.size())};
}

void OffPolicyPolicy::Act(const Vector<float>& obs, Vector<float>& action) {
  obs_.col(0) = obs;
  actor_.Forward(params_.data(), obs_, ws_);
  actor_.Mode(ws_, unit_);
  RescaleActions(spec_, unit_, env_);
  action = env_.col(0);
}

bool OffPolicyPolicy::SampleAction(const Vector<float>& obs, core::Rng& rng,
                                   Vector<float>& action) {
  obs_.col(0) = obs;
  actor_.Forward(params_.data(), obs_, ws_);
  for (int j = 0; j < spec_.act_dim; ++j) eps_(j, 0) = static_cast<float>(rng.Normal());
  actor_.Sample(ws_, eps_, unit_, logp_);
  RescaleActions(spec_, unit_, env_);
  action = env_.col(0);
  return true;
}

void OffPolicyPolicy::Features(const Vector<float>& obs, Vector<float>& f) {
  obs_.col(0) = obs;
  actor_.Forward(params_.data(), obs_, ws_);
  actor_.Mode(ws_, unit_);
  f = unit_.col(0);
}

void OffPolicyPolicy::FeaturesVjp(const Vector<float>& d_f, Vector<float>& d_obs) {
  const int m = spec_.act_dim;
  // f = tanh(mu): only the mean rows of the net output move it.
  ws_.d_out.col(0).head(m) = (d_f.array() * (1.0f - unit_.col(0).array().square())).matrix();
  ws_.d_out.col(0).tail(m).setZero();
  actor_.net().Backward(params_.data(), ws_.d_out.leftCols(1), ws_.net, nullptr, false, true);
  d_obs = ws_.net.d_input.col(0);
}

// ---------------------------------------------------------------------------------------------
// OffPolicyTrainer

namespace {
// The critics' input rows past the observation: the time left, where the task has a time limit.
int CriticExtra(const OffPolicyOptions& options, const envs::EnvSpec& spec) {
  return options.critic_time && spec.max_episode_steps > 0 ? 1 : 0;
}
SacOptions WithCriticExtra(SacOptions sac, int extra) {
  sac.critic_extra = extra;
  return sac;
}
core::ReplaySpec ReplayFor(const envs::EnvSpec& spec, int capacity, int critic_extra) {
  return {capacity, spec.obs_dim + critic_extra, spec.act_dim, spec.num_costs};
}
}  // namespace

OffPolicyTrainer::OffPolicyTrainer(std::vector<std::unique_ptr<envs::Env>> envs,
                                   const OffPolicyOptions& options, std::uint64_t seed)
    : options_(options),
      rng_(seed),
      venv_(std::move(envs), options.num_threads),
      agent_(venv_.spec().obs_dim, venv_.spec().act_dim, venv_.spec().num_costs,
             WithCriticExtra(options.sac, CriticExtra(options, venv_.spec())),
             // the float discount the critics use
             PerStepCostBudget(options.cost_limit, static_cast<float>(options.sac.cost_gamma),
                               venv_.spec().max_episode_steps),
             rng_.Split("agent").key()),
      replay_(ReplayFor(venv_.spec(), options.buffer_size, CriticExtra(options, venv_.spec()))),
      sample_rng_(rng_.Split("actions")),
      replay_rng_(rng_.Split("replay")),
      window_(options.sac.distributional
                  ? TailWindow(options.episode_window, options.sac.cvar_alpha)
                  : options.episode_window,
              venv_.spec().num_costs),
      cost_cvar_({risk::RiskKind::kCvar, risk::Tail::kUpper, options.sac.cvar_alpha}),
      eval_(venv_.spec(), options.sac) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  const envs::EnvSpec& spec = venv_.spec();
  TS_CHECK(CheckOffPolicyEnv(spec).ok()) << "discrete task";
  TS_CHECK_EQ(venv_.num_envs(), options.num_envs);
  const int n = options.num_envs;
  const int extra = CriticExtra(options, spec);
  batch_.Resize(ReplayFor(spec, options.buffer_size, extra), options.sac.batch_size);
  critic_obs_ = Vector<float>::Zero(spec.obs_dim + extra);
  next_critic_obs_ = Vector<float>::Zero(spec.obs_dim + extra);
  episode_length_.assign(options.num_envs, 0);
  obs_ = next_obs_ = Matrix<float>::Zero(spec.obs_dim, n);
  unit_actions_ = env_actions_ = eps_ = Matrix<float>::Zero(spec.act_dim, n);
  logp_ = RowVector<float>::Zero(n);
  step_out_.Resize(spec, n);
  act_ws_ = agent_.actor().MakeWorkspace(n);
  episode_return_.assign(n, 0.0);
  episode_cost_.assign(n, 0.0);
  episode_channel_cost_ = Matrix<double>::Zero(spec.num_costs, n);
  // The window never holds more than its size or one epoch's episodes (one per env step).
  const std::size_t most = static_cast<std::size_t>(
      std::max<std::int64_t>(window_.min_size(), options.steps_per_epoch + n));
  tail_sorted_.reserve(most);
  tail_weights_.reserve(most);
  finished_channel_costs_ = estimate_ = Vector<double>::Zero(spec.num_costs);
  // At most one episode per env step ends: reserve so that collection never allocates.
  epoch_returns_.reserve(static_cast<std::size_t>(options.steps_per_epoch + n));
  epoch_costs_.reserve(static_cast<std::size_t>(options.steps_per_epoch + n));
  lambdas_ = Vector<float>::Zero(spec.num_costs);
  venv_.Seed(rng_.Split("envs").key());
  venv_.Reset(obs_);
}

bool OffPolicyTrainer::Step() {
  const envs::EnvSpec& spec = venv_.spec();
  const int n = options_.num_envs;
  // Uniform actions before learning starts, then the stochastic actor.
  if (summary_.steps < options_.learning_starts) {
    for (int e = 0; e < n; ++e)
      for (int i = 0; i < spec.act_dim; ++i)
        unit_actions_(i, e) = static_cast<float>(sample_rng_.Uniform(-1.0, 1.0));
  } else {
    const SquashedGaussianActor<float>& actor = agent_.actor();
    actor.Forward(agent_.actor_params().data(), obs_, act_ws_);
    for (int e = 0; e < n; ++e)
      for (int i = 0; i < spec.act_dim; ++i) eps_(i, e) = static_cast<float>(sample_rng_.Normal());
    actor.Sample(act_ws_, eps_, unit_actions_, logp_);
  }
  RescaleActions(spec, unit_actions_, env_actions_);
  if (const core::Status s = venv_.Step(env_actions_, step_out_); !s.ok()) {
    summary_.diverged = "non-finite action (" + s.message() + ")";  // finite ones are accepted
    return false;
  }
  const int d = spec.obs_dim, extra = static_cast<int>(critic_obs_.size()) - d;
  const int horizon = spec.max_episode_steps;
  for (int e = 0; e < n; ++e) {
    const bool ended = step_out_.terminated[e] || step_out_.truncated[e];
    // s' is the final observation where the episode ended (a truncation bootstraps from it).
    if (ended)
      next_obs_.col(e) = step_out_.final_obs.col(e);
    else
      next_obs_.col(e) = step_out_.obs.col(e);
    // As the critics see s and s': followed by the time left; with it, the time limit is
    // terminal (V(s, 0) = 0).
    const int t = episode_length_[e]++;
    critic_obs_.head(d) = obs_.col(e);
    next_critic_obs_.head(d) = next_obs_.col(e);
    bool terminal = step_out_.terminated[e] != 0;
    if (extra > 0) {
      critic_obs_(d) = static_cast<float>(horizon - t) / static_cast<float>(horizon);
      next_critic_obs_(d) = static_cast<float>(horizon - t - 1) / static_cast<float>(horizon);
      terminal = terminal || (step_out_.truncated[e] && t + 1 >= horizon);
    }
    replay_.Add(critic_obs_, unit_actions_.col(e), step_out_.rewards(e), step_out_.costs.col(e),
                next_critic_obs_, terminal);
    episode_return_[e] += step_out_.rewards(e);
    const double c = step_out_.costs.col(e).sum();
    episode_cost_[e] += c;
    episode_channel_cost_.col(e) += step_out_.costs.col(e).cast<double>();
    summary_.training_cost_total += c;
    if (ended) {
      epoch_returns_.push_back(episode_return_[e]);
      epoch_costs_.push_back(episode_cost_[e]);
      finished_channel_costs_ = episode_channel_cost_.col(e);
      window_.Push(episode_return_[e], t + 1, finished_channel_costs_);
      episode_channel_cost_.col(e).setZero();
      ++summary_.episodes;
      summary_.violating_episodes += episode_cost_[e] > options_.cost_limit;
      episode_return_[e] = episode_cost_[e] = 0;
      episode_length_[e] = 0;
    }
  }
  obs_ = step_out_.obs;
  summary_.steps += n;
  // Gradient steps: updates_per_step per transition once learning has started.
  if (summary_.steps < options_.learning_starts || replay_.size() == 0) return true;
  for (int u = 0; u < n * options_.updates_per_step; ++u) {
    replay_.Sample(replay_rng_, batch_);
    last_stats_ = agent_.Update(batch_);
    stats_sum_[0] += last_stats_.q_loss;
    stats_sum_[1] += last_stats_.cost_q_loss;
    stats_sum_[2] += last_stats_.actor_loss;
    stats_sum_[3] += last_stats_.entropy;
    stats_sum_[4] += last_stats_.cost_risk;
    ++stats_count_;
  }
  return true;
}

void OffPolicyTrainer::UpdateMultipliers() {
  for (int c = 0; c < static_cast<int>(estimate_.size()); ++c) {
    if (options_.sac.distributional) {
      // Upper-tail CVaR_alpha of the window's episode costs: the distortion's weights on the
      // sorted costs (risk/risk_measure.h), in buffers reserved for the largest window.
      const std::deque<double>& w = window_.costs(c);
      const int n = static_cast<int>(w.size());
      TS_CHECK_LE(static_cast<std::size_t>(n), tail_sorted_.capacity());
      tail_sorted_.assign(w.begin(), w.end());
      std::sort(tail_sorted_.begin(), tail_sorted_.end());
      tail_weights_.resize(static_cast<std::size_t>(n));
      cost_cvar_.Weights(n, tail_weights_.data());
      double v = 0;
      for (int i = 0; i < n; ++i) v += tail_weights_[i] * tail_sorted_[i];
      estimate_(c) = v;
    } else {
      estimate_(c) = window_.MeanCost(c);
    }
    agent_.UpdateMultiplier(c, estimate_(c), options_.cost_limit);
  }
  summary_.constraint_estimate = estimate_.size() > 0 ? estimate_(0) : 0.0;
}

TrainSummary OffPolicyTrainer::Train(std::int64_t total_steps, core::Logger* logger,
                                     const EpochHook& on_epoch_end) {
  const auto start = std::chrono::steady_clock::now();
  const std::int64_t start_steps = summary_.steps;
  const double start_wall = summary_.wall_s;
  const int k = venv_.spec().num_costs;
  while (summary_.steps < total_steps) {
    epoch_returns_.clear();
    epoch_costs_.clear();
    window_.BeginEpoch();
    for (double& v : stats_sum_) v = 0;
    stats_count_ = 0;
    const std::int64_t epoch_end =
        std::min<std::int64_t>(total_steps, summary_.steps + options_.steps_per_epoch);
    while (summary_.steps < epoch_end && Step()) {
    }
    // The episode-cost constraint, from the window that includes the epoch's episodes; no
    // finished episode, no new error, no update.
    if (!options_.sac.step_dual && window_.epoch_count() > 0) UpdateMultipliers();
    double return_mean = NAN, cost_mean = NAN;
    if (!epoch_costs_.empty()) {
      return_mean = cost_mean = 0;
      for (std::size_t i = 0; i < epoch_costs_.size(); ++i) {
        return_mean += epoch_returns_[i] / epoch_returns_.size();
        cost_mean += epoch_costs_[i] / epoch_costs_.size();
      }
      summary_.last_return_mean = return_mean;
      summary_.last_cost_mean = cost_mean;
    }
    ++summary_.epochs;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary_.wall_s = start_wall + wall;
    summary_.steps_per_s = static_cast<double>(summary_.steps - start_steps) / wall;
    summary_.lagrange_multiplier = k > 0 ? agent_.lambda(0) : 0.0;
    const double updates = stats_count_;
    auto mean = [&](int i) { return stats_count_ ? stats_sum_[i] / updates : NAN; };
    if (logger) {
      logger->Log({{"step", static_cast<double>(summary_.steps)},
                   {"return_mean", return_mean},
                   {"cost_mean", cost_mean},
                   {"episodes", static_cast<double>(epoch_costs_.size())},
                   {"lagrange_multiplier", summary_.lagrange_multiplier},
                   {"alpha", agent_.alpha()},
                   {"entropy", mean(3)},
                   {"q_loss", mean(0)},
                   {"cost_q_loss", mean(1)},
                   {"actor_loss", mean(2)},
                   {"cost_risk", mean(4)},
                   {"cost_budget", agent_.cost_budget()},
                   {"constraint_estimate", k > 0 ? estimate_(0) : 0.0},
                   {"updates", updates},
                   {"training_cost_total", summary_.training_cost_total},
                   {"steps_per_s", summary_.steps_per_s}});
    }
    if (summary_.diverged.empty()) CheckFinite();
    if (!summary_.diverged.empty()) break;
    if (on_epoch_end) on_epoch_end(summary_);
  }
  summary_.instabilities = 0;
  for (int i = 0; i < venv_.num_envs(); ++i) summary_.instabilities += venv_.env(i).instabilities();
  if (logger) logger->Finish();
  return summary_;
}

void OffPolicyTrainer::SaveState(core::StateWriter& w) {
  w(agent_, sample_rng_, replay_rng_, obs_, episode_return_, episode_cost_, episode_length_,
    summary_, lambdas_, episode_channel_cost_, window_, estimate_);
  replay_.SaveState(w);
  venv_.SaveState(w);
}

core::Status OffPolicyTrainer::LoadState(core::StateReader& r) {
  r(agent_, sample_rng_, replay_rng_, obs_, episode_return_, episode_cost_, episode_length_,
    summary_, lambdas_, episode_channel_cost_, window_, estimate_);
  if (!r.status().ok()) return r.status();
  if (summary_.steps < 0 || summary_.epochs < 0 || summary_.episodes < 0)
    return core::DataLoss("state snapshot with negative counters");
  if (core::Status s = replay_.LoadState(r); !s.ok()) return s;
  if (core::Status s = venv_.LoadState(r); !s.ok()) return s;
  return r.Finish();
}

void OffPolicyTrainer::CheckFinite() {
  auto finite = [](const Vector<float>& v) { return AllFinite(v.data(), v.size()); };
  for (int i = 0; i < 5; ++i)
    if (!std::isfinite(stats_sum_[i])) {
      static const char* const kNames[] = {"Q loss", "cost Q loss", "actor loss", "entropy",
                                           "cost risk"};
      summary_.diverged = std::string("non-finite ") + kNames[i];
      return;
    }
  if (!finite(agent_.actor_params())) summary_.diverged = "non-finite actor parameters";
  for (int j = 0; j < 2 && summary_.diverged.empty(); ++j)
    if (!finite(agent_.reward_params(j))) summary_.diverged = "non-finite reward critic parameters";
  for (int k = 0; k < agent_.num_costs() && summary_.diverged.empty(); ++k)
    if (!finite(agent_.cost_params(k))) summary_.diverged = "non-finite cost critic parameters";
}

void OffPolicyTrainer::Act(const Vector<float>& obs, Vector<float>& action) {
  eval_.params() = agent_.actor_params();
  eval_.Act(obs, action);
}

bool OffPolicyTrainer::SampleAction(const Vector<float>& obs, core::Rng& rng,
                                    Vector<float>& action) {
  eval_.params() = agent_.actor_params();
  return eval_.SampleAction(obs, rng, action);
}

std::vector<core::TensorRef> OffPolicyTrainer::Tensors() {
  std::vector<core::TensorRef> t;
  auto f32 = [&](const std::string& name, Vector<float>& v) {
    t.push_back(core::TensorRef::F32(name, v.data(), static_cast<std::uint64_t>(v.size())));
  };
  f32("policy/params", agent_.actor_params());
  for (int j = 0; j < 2; ++j) {
    f32("critic/" + std::to_string(j) + "/params", agent_.reward_params(j));
    f32("critic/" + std::to_string(j) + "/target", agent_.reward_target(j));
  }
  for (int k = 0; k < agent_.num_costs(); ++k) {
    f32("cost_critic/" + std::to_string(k) + "/params", agent_.cost_params(k));
    f32("cost_critic/" + std::to_string(k) + "/target", agent_.cost_target(k));
    lambdas_(k) = static_cast<float>(agent_.lambda(k));
  }
  t.push_back(core::TensorRef::F64("sac/log_alpha", agent_.log_alpha().data(), 1));
  f32("lagrange/lambdas", lambdas_);
  return t;
}

}  // namespace tailsafe::algos
