#include "algos/on_policy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;
using core::Vector;

core::Status OnPolicyOptions::Validate() const {
  if (num_envs < 1) return core::InvalidArgument("train.num_envs must be >= 1");
  if (steps_per_env < 1) return core::InvalidArgument("algo.steps_per_env must be >= 1");
  if (update_epochs < 1) return core::InvalidArgument("algo.update_epochs must be >= 1");
  if (minibatch_size < 1 || minibatch_size > num_envs * steps_per_env)
    return core::InvalidArgument("algo.minibatch_size must lie in [1, num_envs * steps_per_env]");
  if (!(gamma > 0 && gamma <= 1) || !(cost_gamma > 0 && cost_gamma <= 1))
    return core::InvalidArgument("algo.gamma and algo.cost_gamma must lie in (0, 1]");
  if (!(gae_lambda >= 0 && gae_lambda <= 1) || !(cost_lambda >= 0 && cost_lambda <= 1))
    return core::InvalidArgument("algo.gae_lambda and algo.cost_lambda must lie in [0, 1]");
  if (!(target_kl > 0)) return core::InvalidArgument("algo.target_kl must be positive");
  if (!(cost_limit >= 0)) return core::InvalidArgument("cost limit must be >= 0");
  if (episode_window < 1) return core::InvalidArgument("algo.episode_window must be >= 1");
  if (!(update.clip_eps > 0)) return core::InvalidArgument("algo.clip must be positive");
  if (!(update.bound_loss_coef >= 0) || !std::isfinite(update.bound_loss_coef))
    return core::InvalidArgument("algo.bound_loss_coef must be finite and >= 0");
  if (!(update.smooth_coef >= 0) || !std::isfinite(update.smooth_coef))
    return core::InvalidArgument("robust.smooth_coef must be finite and >= 0");
  if (!(update.smooth_epsilon >= 0) || !std::isfinite(update.smooth_epsilon))
    return core::InvalidArgument("robust.smooth_epsilon must be finite and >= 0");
  if (update.smooth_coef > 0 && update.smooth_epsilon == 0)
    return core::InvalidArgument("robust.smooth_epsilon must be positive with robust.smooth_coef");
  if (update.smooth_steps < 1) return core::InvalidArgument("robust.smooth_steps must be >= 1");
  if (core::Status s = threshold.Validate(); !s.ok()) return s;
  if (core::Status s = net.actor_adam.Validate(); !s.ok()) return s;
  return net.critic_adam.Validate();
}

std::unique_ptr<core::Policy<float>> MakePolicy(const envs::EnvSpec& spec,
                                                const core::PolicyOptions& options) {
  if (spec.discrete())
    return std::make_unique<core::CategoricalPolicy<float>>(spec.obs_dim, spec.num_actions,
                                                            options);
  return std::make_unique<core::GaussianPolicy<float>>(spec.obs_dim, spec.act_dim, options);
}

namespace {
// The critics' input rows past the observation: the time left, where the task has a time limit.
int CriticExtra(const OnPolicyOptions& options, const envs::EnvSpec& spec) {
  return options.critic_time && spec.max_episode_steps > 0 ? 1 : 0;
}
ActorCriticOptions CriticNets(ActorCriticOptions net, int minibatch, int critic_extra) {
  net.max_minibatch = minibatch;
  net.critic_extra_inputs = critic_extra;
  return net;
}
}  // namespace

OnPolicyTrainer::OnPolicyTrainer(std::vector<std::unique_ptr<envs::Env>> envs,
                                 const OnPolicyOptions& options, std::uint64_t seed,
                                 bool cost_critics)
    : options_(options),
      rng_(seed),
      venv_(std::move(envs), options.num_threads),
      ac_(MakePolicy(venv_.spec(), options.net.policy), cost_critics ? venv_.spec().num_costs : 0,
          CriticNets(options.net, options.minibatch_size, CriticExtra(options, venv_.spec())),
          rng_),
      normalizer_(venv_.spec().obs_dim),
      rollout_({options.steps_per_env, options.num_envs, venv_.spec().obs_dim, venv_.spec().act_dim,
                ac_.policy().dist_dim(), venv_.spec().num_costs,
                CriticExtra(options, venv_.spec())}),
      window_(std::max(1, options.episode_window), venv_.spec().num_costs),
      threshold_(options.threshold, options.cost_limit),
      update_pool_(std::min(2, std::max(1, options.num_threads))),
      sample_rng_(rng_.Split("actions")),
      shuffle_rng_(rng_.Split("minibatches")),
      horizon_(venv_.spec().max_episode_steps) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  TS_CHECK_EQ(venv_.num_envs(), options.num_envs);
  const envs::EnvSpec& spec = venv_.spec();
  const int n = options.num_envs, k = spec.num_costs;
  lambdas_ = Vector<float>::Zero(k);
  raw_obs_ = obs_ = final_obs_ = Matrix<float>::Zero(spec.obs_dim, n);
  raw_ = actions_ = Matrix<float>::Zero(spec.act_dim, n);
  dist_ = Matrix<float>::Zero(ac_.policy().dist_dim(), n);
  logp_ = RowVector<float>::Zero(n);
  step_out_.Resize(spec, n);
  act_ws_ = ac_.policy().MakeWorkspace(n);
  value_ws_ = ac_.critic().MakeWorkspace(n);
  episode_return_.assign(n, 0.0);
  episode_cost_.assign(n, 0.0);
  episode_length_.assign(n, 0);
  final_steps_.assign(n, 0);
  critic_obs_ = Matrix<float>::Zero(spec.obs_dim + critic_extra(), n);
  episode_channel_cost_ = Matrix<double>::Zero(k, n);
  finished_channel_costs_ = Vector<double>::Zero(k);
  perm_.resize(rollout_.size());
  eval_ws_ = ac_.policy().MakeWorkspace(1);
  eval_obs_ = Matrix<float>::Zero(spec.obs_dim, 1);
  eval_critic_obs_ = Matrix<float>::Zero(spec.obs_dim + critic_extra(), 1);
  eval_action_ = eval_raw_ = Matrix<float>::Zero(spec.act_dim, 1);
  eval_logp_ = RowVector<float>::Zero(1);
  venv_.Seed(rng_.Split("envs").key());
  venv_.Reset(raw_obs_);
  value_row_ = RowVector<float>::Zero(n);
  cost_value_rows_ = Matrix<float>::Zero(k, n);
}

void OnPolicyTrainer::CriticInput(const Matrix<float>& obs, const std::vector<int>& steps,
                                  Matrix<float>& out) const {
  const int d = static_cast<int>(obs.rows());
  out.topRows(d) = obs;
  if (critic_extra() == 0) return;
  for (Eigen::Index e = 0; e < obs.cols(); ++e)
    out(d, e) = static_cast<float>(horizon_ - steps[e]) / static_cast<float>(horizon_);
}

void OnPolicyTrainer::CriticInputAt(const Matrix<float>& obs, double tau,
                                    Matrix<float>& out) const {
  const int d = static_cast<int>(obs.rows());
  out.topRows(d) = obs;
  if (critic_extra() > 0) out.row(d).setConstant(static_cast<float>(tau));
}

void OnPolicyTrainer::EvaluateCritics(const Matrix<float>& obs, Slot, int) {
  const core::Mlp<float>& critic = ac_.critic();
  critic.Forward(ac_.critic_params().data(), obs, value_ws_);
  value_row_ = value_ws_.output();
  for (int c = 0; c < ac_.num_costs(); ++c) {
    critic.Forward(ac_.cost_critic_params(c).data(), obs, value_ws_);
    cost_value_rows_.row(c) = value_ws_.output();
  }
}

// A rollout in which channel k paid no cost holds no sample of that cost: the Monte Carlo
// estimate of grad J_c,k from it is zero, and its GAE advantages are only the cost critic's
// temporal differences. Standardising those (normalize_advantages_cost) would blow critic noise
// up to unit variance and weigh it by lambda_k / (1 + lambda_k) against the reward; measured on
// cartpole-safe at d = 5 (ppo-pid, seed 6), a multiplier left at ~14 by an earlier violation then
// drove a balancing policy (return 500) down to return 11 at zero cost. With
// algo.zero_cost_free_advantages such channels get zero advantages, so the policy step follows
// the reward alone until cost reappears.
void OnPolicyTrainer::ZeroCostFreeAdvantages() {
  for (Eigen::Index c = 0; c < rollout_.costs.rows(); ++c)
    if ((rollout_.costs.row(c).array() == 0.0f).all()) rollout_.cost_advantages.row(c).setZero();
}

void OnPolicyTrainer::AfterAdvantages() {
  if (options_.zero_cost_free_advantages) ZeroCostFreeAdvantages();
}

void OnPolicyTrainer::NormalizeCostAdvantages() {
  const PpoUpdateOptions& u = options_.update;
  if (u.cost_advantages_per_minibatch || !(u.normalize_advantages_cost || u.center_cost_advantages))
    return;
  for (Eigen::Index c = 0; c < rollout_.cost_advantages.rows(); ++c)
    core::NormalizeAdvantages(rollout_.cost_advantages.row(c), !u.normalize_advantages_cost);
}

void OnPolicyTrainer::EstimateConstraints(Vector<double>& estimate) {
  for (Eigen::Index c = 0; c < estimate.size(); ++c)
    estimate(c) = window_.MeanCost(static_cast<int>(c));
}

Vector<double> OnPolicyTrainer::ConstraintPerStep(const Vector<double>& estimate) const {
  const int k = static_cast<int>(estimate.size());
  Vector<double> c(k);
  for (int j = 0; j < k; ++j) {
    if (!window_.empty()) {
      c(j) = (estimate(j) - cost_limit_now()) / window_.MeanLength();
    } else {
      c(j) = rollout_.costs.row(j).cast<double>().mean() -
             cost_limit_now() / std::max(1, venv_.spec().max_episode_steps);
    }
  }
  return c;
}

bool OnPolicyTrainer::Collect() {
  const int n = options_.num_envs;
  const core::Policy<float>& pi = ac_.policy();
  const float* params = ac_.policy_params().data();
  for (int t = 0; t < options_.steps_per_env; ++t) {
    // Observations as the policy sees them.
    obs_ = raw_obs_;
    if (options_.normalize_obs) normalizer_.Normalize(obs_, true);
    pi.Forward(params, obs_, act_ws_);
    pi.Sample(params, act_ws_, sample_rng_, raw_, actions_, logp_);
    pi.DistParams(params, act_ws_, dist_);
    const int col0 = rollout_.Column(t, 0);
    rollout_.obs.middleCols(col0, n) = obs_;
    rollout_.raw_actions.middleCols(col0, n) = raw_;
    rollout_.old_dist.middleCols(col0, n) = dist_;
    rollout_.logp.segment(col0, n) = logp_;
    CriticInput(obs_, episode_length_, critic_obs_);
    rollout_.critic_obs.middleCols(col0, n) = critic_obs_;
    EvaluateCritics(critic_obs_, Slot::kRollout, col0);
    rollout_.values.segment(col0, n) = value_row_;
    rollout_.cost_values.middleCols(col0, n) = cost_value_rows_;
    if (const core::Status s = venv_.Step(actions_, step_out_); !s.ok()) {
      // Well-formed actions are always accepted: a rejected one is non-finite.
      summary_.diverged = "non-finite action (" + s.message() + ")";
      return false;
    }
    rollout_.rewards.segment(col0, n) = step_out_.rewards;
    rollout_.costs.middleCols(col0, n) = step_out_.costs;
    bool any_truncated = false;
    for (int e = 0; e < n; ++e) {
      // With the time observed, the time limit is a terminal state of the critics' finite-horizon
      // problem (V(s, tau = 0) = 0); an instability cut-off before it still bootstraps.
      const bool time_limit =
          critic_extra() > 0 && step_out_.truncated[e] && episode_length_[e] + 1 >= horizon_;
      rollout_.terminated[col0 + e] = step_out_.terminated[e] || time_limit;
      rollout_.truncated[col0 + e] = step_out_.truncated[e] && !time_limit;
      any_truncated = any_truncated || rollout_.truncated[col0 + e];
      final_steps_[e] = episode_length_[e] + 1;
      episode_return_[e] += step_out_.rewards(e);
      const double c = step_out_.costs.col(e).sum();
      // cost accrued before this step (the episode-reference risk advantages), then this step's
      OnStep(col0 + e, e);
      episode_channel_cost_.col(e) += step_out_.costs.col(e).cast<double>();
      episode_cost_[e] += c;
      ++episode_length_[e];
      summary_.training_cost_total += c;
      if (step_out_.terminated[e] || step_out_.truncated[e]) {
        finished_returns_.push_back(episode_return_[e]);
        finished_costs_.push_back(episode_cost_[e]);
        finished_channel_costs_ = episode_channel_cost_.col(e);
        window_.Push(episode_return_[e], episode_length_[e], finished_channel_costs_);
        OnEpisodeEnd(episode_return_[e], episode_length_[e], finished_channel_costs_);
        ++summary_.episodes;
        summary_.violating_episodes += episode_cost_[e] > options_.cost_limit;
        episode_return_[e] = episode_cost_[e] = 0;
        episode_length_[e] = 0;
        episode_channel_cost_.col(e).setZero();
      }
    }
    // Truncated episodes bootstrap from the value of their final observation.
    if (any_truncated) {
      final_obs_ = step_out_.final_obs;
      if (options_.normalize_obs) normalizer_.Normalize(final_obs_, false);
      CriticInput(final_obs_, final_steps_, critic_obs_);
      EvaluateCritics(critic_obs_, Slot::kBootstrap, col0);
      rollout_.bootstrap_values.segment(col0, n) = value_row_;
      rollout_.bootstrap_cost_values.middleCols(col0, n) = cost_value_rows_;
    }
    raw_obs_ = step_out_.obs;
    summary_.steps += n;
  }
  // Values after the last step.
  obs_ = raw_obs_;
  if (options_.normalize_obs) normalizer_.Normalize(obs_, false);
  CriticInput(obs_, episode_length_, critic_obs_);
  EvaluateCritics(critic_obs_, Slot::kLast, 0);
  rollout_.last_values = value_row_.transpose();
  rollout_.last_cost_values = cost_value_rows_;
  return true;
}

void OnPolicyTrainer::CheckFinite(double kl, double entropy, double value_loss) {
  auto finite = [](const Vector<float>& v) { return AllFinite(v.data(), v.size()); };
  if (!finite(ac_.policy_params())) {
    summary_.diverged = "non-finite policy parameters";
  } else if (!finite(ac_.critic_params())) {
    summary_.diverged = "non-finite critic parameters";
  } else if (!std::isfinite(kl) || !std::isfinite(entropy) || !std::isfinite(value_loss)) {
    summary_.diverged = !std::isfinite(value_loss) ? "non-finite value loss"
                        : !std::isfinite(kl)       ? "non-finite approximate KL"
                                                   : "non-finite entropy";
  } else {
    for (int c = 0; c < ac_.num_costs() && summary_.diverged.empty(); ++c)
      if (!finite(ac_.cost_critic_params(c)))
        summary_.diverged = "non-finite cost critic parameters (channel " + std::to_string(c) + ")";
    if (summary_.diverged.empty()) summary_.diverged = CheckOwnFinite();
  }
}

void OnPolicyTrainer::Shuffle() {
  core::Rng& rng = shuffle_rng_;
  std::iota(perm_.begin(), perm_.end(), 0);
  for (int i = static_cast<int>(perm_.size()) - 1; i > 0; --i)
    std::swap(perm_[i], perm_[rng.UniformInt(static_cast<std::uint64_t>(i + 1))]);
}

void OnPolicyTrainer::SetSmoothRadius() {
  const double eps = options_.update.smooth_epsilon;
  core::Vector<float> r =
      core::Vector<float>::Constant(policy().obs_dim(), static_cast<float>(eps));
  if (options_.normalize_obs) {
    const core::RunningMeanStd& st = normalizer_.stats();
    for (Eigen::Index j = 0; j < r.size(); ++j)
      r(j) = static_cast<float>(eps / std::sqrt(st.var()(j) + normalizer_.options().eps));
  }
  ac_.SetSmoothRadius(r);
}

PpoStepStats OnPolicyTrainer::UpdateMinibatch(const int* indices) {
  return ac_.UpdateMinibatch(rollout_, indices, options_.minibatch_size,
                             ac_.num_costs() > 0 ? lambdas_ : no_lambdas_, options_.update,
                             &update_pool_);
}

OnPolicyTrainer::UpdateStats OnPolicyTrainer::PpoEpochs() {
  UpdateStats u;
  // After the multipliers (the qp dual linearises the raw advantages), before the minibatches.
  NormalizeCostAdvantages();
  if (options_.update.smooth_coef > 0) SetSmoothRadius();
  if (bc_ && bc_options_.coef > 0) bc_->Normalize(options_.normalize_obs ? &normalizer_ : nullptr);
  for (int epoch = 0; epoch < options_.update_epochs; ++epoch) {
    Shuffle();
    double epoch_kl = 0;
    int epoch_updates = 0;
    const int count = static_cast<int>(perm_.size()) / options_.minibatch_size;
    const bool through_pass = PassesThroughUpdatePass() && count > 0;
    if (through_pass) {
      pass_stats_.resize(count);
      ac_.UpdatePass(rollout_, perm_.data(), count, options_.minibatch_size,
                     ac_.num_costs() > 0 ? lambdas_ : no_lambdas_, options_.update, &update_pool_,
                     pass_stats_.data());
    }
    for (int i = 0; i < count; ++i) {
      const PpoStepStats st = through_pass
                                  ? pass_stats_[i]
                                  : UpdateMinibatch(perm_.data() + i * options_.minibatch_size);
      epoch_kl += st.surrogate.approx_kl;
      u.entropy += st.entropy;
      u.smoothness += st.smoothness;
      u.bc_nll += st.bc_nll;
      u.value_loss += st.value_loss;
      ++epoch_updates;
      ++u.updates;
    }
    u.kl_sum += epoch_kl;
    if (epoch_kl / epoch_updates > options_.target_kl) break;
  }
  return u;
}

OnPolicyTrainer::UpdateStats OnPolicyTrainer::Update(const Vector<double>&) { return PpoEpochs(); }

core::Status OnPolicyTrainer::SetDemonstrations(const Demonstrations& demos,
                                                const BcOptions& options) {
  if (options.coef > 0 && !ppo_actor_steps())
    return core::InvalidArgument(
        "option 'bc.coef': this learner takes no PPO actor steps (bc.pretrain_steps works)");
  const core::Policy<float>& pi = ac_.policy();
  if (demos.obs_dim() != pi.obs_dim() || demos.act_dim() != pi.action_dim() ||
      (demos.num_actions > 0) != pi.discrete())
    return core::InvalidArgument("option 'bc.demos': the demonstrations of " + demos.env +
                                 " do not fit this task's observations and actions");
  bc_options_ = options;
  bc_rng_ = rng_.Split("behaviour_cloning");
  bc_ = std::make_unique<BehaviourCloning>(pi, demos, options.batch_size, &bc_rng_);
  ac_.SetBehaviourCloning(bc_.get(), static_cast<float>(options.coef));
  return core::Status::Ok();
}

void OnPolicyTrainer::PretrainBc() {
  if (options_.normalize_obs) normalizer_.stats().Update(bc_->demonstrations().obs);
  bc_->Normalize(options_.normalize_obs ? &normalizer_ : nullptr);
  Vector<float>& params = ac_.policy_params();
  Vector<float> grad = Vector<float>::Zero(params.size());
  core::AdamOptions adam = options_.net.actor_adam;
  adam.lr = bc_options_.lr;
  core::Adam<float> opt(static_cast<int>(params.size()), adam);
  for (long long s = 0; s < bc_options_.pretrain_steps; ++s) {
    grad.setZero();
    bc_->AddGradient(params.data(), 1.0f, grad.data());
    core::ClipGradNorm<float>(grad, options_.update.max_grad_norm);
    opt.Step(params, grad);
  }
  summary_.bc_pretrain_nll = bc_->MeanNll(params.data());
}

TrainSummary OnPolicyTrainer::Train(std::int64_t total_steps, core::Logger* logger,
                                    const EpochHook& epoch_end) {
  if (bc_ && bc_options_.pretrain_steps > 0 && summary_.steps == 0 && summary_.epochs == 0)
    PretrainBc();
  const auto start = std::chrono::steady_clock::now();
  const std::int64_t start_steps = summary_.steps;
  const double start_wall = summary_.wall_s;
  const int k = venv_.spec().num_costs;
  Vector<double> estimate = Vector<double>::Zero(k);  // J_c,k (dppo-lag: rho_con,k) over the window
  const std::int64_t epoch_steps =
      static_cast<std::int64_t>(options_.num_envs) * options_.steps_per_env;
  const std::int64_t num_epochs = (total_steps + epoch_steps - 1) / epoch_steps;
  while (summary_.steps < total_steps) {
    double lr_scale = 1.0;
    if (options_.anneal_lr) {  // CleanRL: frac = 1 - (iteration - 1) / num_iterations
      lr_scale =
          1.0 - static_cast<double>(summary_.steps / epoch_steps) / static_cast<double>(num_epochs);
      ScaleLearningRates(lr_scale);
    }
    finished_returns_.clear();
    finished_costs_.clear();
    window_.BeginEpoch();
    BeginEpoch();
    if (!Collect()) {
      ++summary_.epochs;
      break;
    }
    rollout_.ComputeAdvantages(options_.gamma, options_.gae_lambda, options_.cost_gamma,
                               options_.cost_lambda);
    AfterAdvantages();
    // The constraint estimates, from the window that includes the episodes that just ended.
    EstimateConstraints(estimate);
    // Multipliers first, so that this epoch's policy step uses the fresh cost (Stooke et al.
    // 2020, Algorithm 2; OmniSafe); no finished episode, no new error, no update.
    // The threshold d_t from the same window (adaptive_threshold.h; fixed: d).
    if (!finished_costs_.empty()) {
      threshold_.Update(window_.MeanReturn(), window_.StdReturn(),
                        static_cast<double>(summary_.steps) / static_cast<double>(total_steps));
      UpdateMultipliers(estimate);
    }
    const UpdateStats u = Update(estimate);
    const double kl_sum = u.kl_sum, entropy = u.entropy, value_loss = u.value_loss;
    const int updates = u.updates;
    double cost_mean = NAN, return_mean = NAN;
    if (!finished_costs_.empty()) {
      return_mean = cost_mean = 0;
      for (double r : finished_returns_) return_mean += r / finished_returns_.size();
      for (double c : finished_costs_) cost_mean += c / finished_costs_.size();
      summary_.last_return_mean = return_mean;
      summary_.last_cost_mean = cost_mean;
    }
    summary_.constraint_estimate = k > 0 ? estimate(0) : 0.0;
    ++summary_.epochs;
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary_.wall_s = start_wall + wall;
    summary_.steps_per_s = static_cast<double>(summary_.steps - start_steps) / wall;
    summary_.lagrange_multiplier = k > 0 ? lambdas_(0) : 0.0;
    if (logger) {
      core::LogRow row{{"step", static_cast<double>(summary_.steps)},
                       {"return_mean", return_mean},
                       {"cost_mean", cost_mean},
                       {"episodes", static_cast<double>(finished_costs_.size())},
                       {"lagrange_multiplier", summary_.lagrange_multiplier},
                       {"constraint_estimate", summary_.constraint_estimate},
                       {"approx_kl", updates ? kl_sum / updates : 0.0},
                       {"entropy", updates ? entropy / updates : 0.0},
                       {"value_loss", updates ? value_loss / updates : 0.0},
                       {"training_cost_total", summary_.training_cost_total},
                       {"steps_per_s", summary_.steps_per_s},
                       {"episode_length", window_.MeanLength()},
                       {"lr_scale", lr_scale},
                       {"cost_threshold", threshold_.value()}};
      if (options_.update.smooth_coef > 0)
        row.emplace_back("smoothness_kl", updates ? u.smoothness / updates : 0.0);
      if (bc_ && bc_options_.coef > 0)
        row.emplace_back("bc_nll", updates ? u.bc_nll / updates : 0.0);
      // Channels past the first under their own names.
      for (int c = 1; c < k; ++c) {
        row.emplace_back("lagrange_multiplier_" + std::to_string(c), lambdas_(c));
        row.emplace_back("constraint_estimate_" + std::to_string(c), estimate(c));
      }
      logger->Log(row);
    }
    CheckFinite(updates ? kl_sum / updates : 0.0, updates ? entropy / updates : 0.0,
                updates ? value_loss / updates : 0.0);
    if (!summary_.diverged.empty()) break;
    if (epoch_end) epoch_end(summary_);
  }
  summary_.instabilities = 0;
  for (int i = 0; i < venv_.num_envs(); ++i) summary_.instabilities += venv_.env(i).instabilities();
  if (logger) logger->Finish();
  return summary_;
}

void OnPolicyTrainer::Act(const core::Vector<float>& obs, core::Vector<float>& action) {
  // One observation at a time, in preallocated buffers.
  eval_obs_.col(0) = obs;
  if (options_.normalize_obs) normalizer_.Normalize(eval_obs_, false);
  ac_.policy().Forward(ac_.policy_params().data(), eval_obs_, eval_ws_);
  ac_.policy().Mode(ac_.policy_params().data(), eval_ws_, eval_action_);
  action = eval_action_.col(0);
}

bool OnPolicyTrainer::SampleAction(const Vector<float>& obs, core::Rng& rng,
                                   Vector<float>& action) {
  eval_obs_.col(0) = obs;
  if (options_.normalize_obs) normalizer_.Normalize(eval_obs_, false);
  ac_.policy().Forward(ac_.policy_params().data(), eval_obs_, eval_ws_);
  ac_.policy().Sample(ac_.policy_params().data(), eval_ws_, rng, eval_raw_, eval_action_,
                      eval_logp_);
  action = eval_action_.col(0);
  return true;
}

std::vector<core::TensorRef> OnPolicyTrainer::Tensors() {
  std::vector<core::TensorRef> t;
  t.push_back(core::TensorRef::F32(tensor::kPolicy, ac_.policy_params().data(),
                                   ac_.policy_params().size()));
  t.push_back(core::TensorRef::F32("critic/params", ac_.critic_params().data(),
                                   ac_.critic_params().size()));
  for (int c = 0; c < ac_.num_costs(); ++c)
    t.push_back(core::TensorRef::F32("cost_critic/" + std::to_string(c) + "/params",
                                     ac_.cost_critic_params(c).data(),
                                     ac_.cost_critic_params(c).size()));
  normalizer_.AppendTensors(tensor::kObsNorm, &t);
  t.push_back(core::TensorRef::F32("lagrange/lambdas", lambdas_.data(), lambdas_.size()));
  AppendTensors(&t);
  return t;
}

template <typename Archive>
void OnPolicyTrainer::State(Archive& a) {
  a(ac_, normalizer_, lambdas_, sample_rng_, shuffle_rng_, raw_obs_, episode_return_, episode_cost_,
    episode_length_, episode_channel_cost_, window_, threshold_, summary_, bc_rng_);
}

void OnPolicyTrainer::SaveState(core::StateWriter& w) {
  State(w);
  SaveOwnState(w);
  venv_.SaveState(w);
}

core::Status OnPolicyTrainer::LoadState(core::StateReader& r) {
  State(r);
  LoadOwnState(r);
  if (!r.status().ok()) return r.status();
  if (summary_.steps < 0 || summary_.epochs < 0 || summary_.episodes < 0)
    return core::DataLoss("state snapshot with negative counters");
  if (core::Status s = venv_.LoadState(r); !s.ok()) return s;
  return r.Finish();
}

OnPolicyPolicy::OnPolicyPolicy(const envs::EnvSpec& spec, const OnPolicyOptions& options,
                               const risk::QuantileCriticOptions* cost_critic)
    : options_(options),
      pi_(MakePolicy(spec, options.net.policy)),
      params_(pi_->num_params()),
      norm_(spec.obs_dim),
      quantile_(cost_critic != nullptr && spec.num_costs == 1),
      qc_(spec.obs_dim + CriticExtra(options, spec),
          cost_critic ? *cost_critic : risk::QuantileCriticOptions{}),
      qc_params_(Vector<float>::Zero(quantile_ ? qc_.num_params() : 0)),
      ws_(pi_->MakeWorkspace(1)),
      qws_(qc_.MakeWorkspace(1)),
      x_(spec.obs_dim, 1),
      a_(spec.act_dim, 1),
      raw_(spec.act_dim, 1),
      critic_x_(Matrix<float>::Ones(spec.obs_dim + CriticExtra(options, spec), 1)),
      logp_(1),
      feature_obs_(Vector<float>::Zero(spec.obs_dim)),
      d_x_(Vector<float>::Zero(spec.obs_dim)) {}

std::vector<core::TensorRef> OnPolicyPolicy::Tensors() {
  std::vector<core::TensorRef> t = {
      core::TensorRef::F32(tensor::kPolicy, params_.data(), params_.size())};
  norm_.AppendTensors(tensor::kObsNorm, &t);
  if (quantile_)
    t.push_back(core::TensorRef::F32(std::string(tensor::kQuantileCost) + "0/params",
                                     qc_params_.data(), qc_params_.size()));
  return t;
}

void OnPolicyPolicy::Forward(const Vector<float>& obs) {
  x_.col(0) = obs;
  if (options_.normalize_obs) norm_.Normalize(x_, false);
  pi_->Forward(params_.data(), x_, ws_);
}

void OnPolicyPolicy::Act(const Vector<float>& obs, Vector<float>& action) {
  Forward(obs);
  pi_->Mode(params_.data(), ws_, a_);
  action = a_.col(0);
}

bool OnPolicyPolicy::SampleAction(const Vector<float>& obs, core::Rng& rng, Vector<float>& action) {
  Forward(obs);
  pi_->Sample(params_.data(), ws_, rng, raw_, a_, logp_);
  action = a_.col(0);
  return true;
}

void OnPolicyPolicy::Features(const Vector<float>& obs, Vector<float>& f) {
  feature_obs_ = obs;
  Forward(obs);
  if (pi_->discrete()) {
    f = ws_.dist.col(0);
  } else {
    pi_->Mode(params_.data(), ws_, a_);
    f = a_.col(0);
  }
}

void OnPolicyPolicy::FeaturesVjp(const Vector<float>& d_f, Vector<float>& d_obs) {
  auto d_net = ws_.d_out.col(0);
  if (pi_->discrete()) {
    // f = z - logsumexp(z): df/dz' d_f = d_f - softmax(z) sum(d_f).
    const auto logp = ws_.dist.col(0);
    d_net = d_f - logp.array().exp().matrix() * d_f.sum();
  } else if (static_cast<const core::GaussianPolicy<float>&>(*pi_).squash()) {
    d_net = (d_f.array() * (1.0f - a_.col(0).array().square())).matrix();  // f = tanh(mean)
  } else {
    d_net = d_f;
  }
  pi_->net().Backward(params_.data(), ws_.d_out.leftCols(1), ws_.net, nullptr, false, true);
  d_x_ = ws_.net.d_input.col(0);
  if (options_.normalize_obs)
    norm_.Backward(feature_obs_, d_x_, d_obs);
  else
    d_obs = d_x_;
}

std::vector<double> OnPolicyPolicy::CostAtoms(const Vector<float>& obs) {
  if (!quantile_) return {};
  x_.col(0) = obs;
  if (options_.normalize_obs) norm_.Normalize(x_, false);
  // At an episode's start: the time left is 1 (the row past obs_dim stays 1).
  critic_x_.topRows(x_.rows()) = x_;
  qc_.Forward(qc_params_.data(), critic_x_, qws_);
  std::vector<double> atoms(qc_.num_quantiles());
  for (int i = 0; i < qc_.num_quantiles(); ++i) atoms[i] = qws_.output()(i, 0);
  return atoms;
}

}  // namespace tailsafe::algos
