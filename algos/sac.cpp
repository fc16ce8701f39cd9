#include "algos/sac.h"

#include <algorithm>
#include <cmath>

#include "core/stable_math.h"
#include "risk/risk_measure.h"

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;
using core::Vector;

using core::kHalfLog2Pi;
using core::LogOneMinusTanhSq;
using core::Softplus;

// ---------------------------------------------------------------------------------------------
// Math

double PerStepCostBudget(double episode_limit, double gamma, int horizon) {
  TS_CHECK(horizon > 0 && gamma > 0 && gamma <= 1);
  if (gamma == 1.0) return episode_limit;
  return episode_limit * (1.0 - std::pow(gamma, horizon)) / ((1.0 - gamma) * horizon);
}

template <typename S>
void PolyakUpdate(S tau, core::ConstVectorRef<S> online, core::VectorRef<S> target) {
  TS_CHECK_EQ(online.size(), target.size());
  target = (S(1) - tau) * target + tau * online;
}

double TemperatureLoss(double log_alpha, double mean_logp, double target_entropy, double* grad) {
  const double loss = -std::exp(log_alpha) * (mean_logp + target_entropy);
  if (grad) *grad = loss;  // d/dlog alpha of -exp(log alpha) c is the loss itself
  return loss;
}

template <typename S>
void SoftTdTargets(ConstRowVectorRef<S> rewards, ConstRowVectorRef<S> terminated,
                   ConstMatrixRef<S> q1, ConstMatrixRef<S> q2, ConstRowVectorRef<S> logp_next,
                   S alpha, S gamma, MatrixRef<S> targets) {
  for (Eigen::Index b = 0; b < rewards.size(); ++b) {
    const S discount = terminated(b) > S(0.5) ? S(0) : gamma;
    targets(0, b) = rewards(b) + discount * (std::min(q1(0, b), q2(0, b)) - alpha * logp_next(b));
  }
}

template <typename S>
void TruncatedMixtureTargets(ConstRowVectorRef<S> rewards, ConstRowVectorRef<S> terminated,
                             ConstMatrixRef<S> atoms1, ConstMatrixRef<S> atoms2,
                             ConstRowVectorRef<S> logp_next, S alpha, S gamma, int drop_per_net,
                             MatrixRef<S> pooled, MatrixRef<S> targets) {
  const Eigen::Index n = atoms1.rows(), m = 2 * n - 2 * drop_per_net;
  TS_CHECK_EQ(atoms2.rows(), n);
  TS_CHECK(m >= 1 && targets.rows() == m && pooled.rows() == 2 * n);
  for (Eigen::Index b = 0; b < rewards.size(); ++b) {
    // Both columns are sorted (monotone critics): merging sorts the mixture in O(N).
    std::merge(atoms1.col(b).data(), atoms1.col(b).data() + n, atoms2.col(b).data(),
               atoms2.col(b).data() + n, pooled.col(b).data());
    const S discount = terminated(b) > S(0.5) ? S(0) : gamma;
    targets.col(b) =
        (rewards(b) + discount * (pooled.col(b).head(m).array() - alpha * logp_next(b))).matrix();
  }
}

template <typename S>
double SquaredTdLoss(ConstMatrixRef<S> q, ConstMatrixRef<S> targets, MatrixRef<S> grad) {
  const S inv_b = S(1) / static_cast<S>(q.cols());
  grad = (q - targets) * inv_b;
  return 0.5 * (q - targets).template cast<double>().squaredNorm() / static_cast<double>(q.cols());
}

#define TS_INSTANTIATE_SAC_MATH(S)                                                              \
  template void PolyakUpdate<S>(S, core::ConstVectorRef<S>, core::VectorRef<S>);                \
  template void SoftTdTargets<S>(ConstRowVectorRef<S>, ConstRowVectorRef<S>, ConstMatrixRef<S>, \
                                 ConstMatrixRef<S>, ConstRowVectorRef<S>, S, S, MatrixRef<S>);  \
  template void TruncatedMixtureTargets<S>(                                                     \
      ConstRowVectorRef<S>, ConstRowVectorRef<S>, ConstMatrixRef<S>, ConstMatrixRef<S>,         \
      ConstRowVectorRef<S>, S, S, int, MatrixRef<S>, MatrixRef<S>);                             \
  template double SquaredTdLoss<S>(ConstMatrixRef<S>, ConstMatrixRef<S>, MatrixRef<S>);
TS_INSTANTIATE_SAC_MATH(float)
TS_INSTANTIATE_SAC_MATH(double)
#undef TS_INSTANTIATE_SAC_MATH

// ---------------------------------------------------------------------------------------------
// Actor

template <typename S>
SquashedGaussianActor<S>::SquashedGaussianActor(int obs_dim, int act_dim,
                                                const SacActorOptions& options)
    : act_dim_(act_dim),
      options_(options),
      net_(core::MlpSpec{obs_dim, options.hidden, 2 * act_dim, options.activation,
                         core::Activation::kIdentity}) {
  TS_CHECK(act_dim > 0 && options.log_std_min < options.log_std_max);
}

template <typename S>
void SquashedGaussianActor<S>::Init(core::VectorRef<S> params, core::Rng& rng) const {
  net_.Init(params, rng, {core::InitScheme::kOrthogonal, 1.4142135623730951, 0.01});
}

template <typename S>
SacActorWorkspace<S> SquashedGaussianActor<S>::MakeWorkspace(int max_batch) const {
  return {net_.MakeWorkspace(max_batch), Matrix<S>::Zero(2 * act_dim_, max_batch)};
}

template <typename S>
void SquashedGaussianActor<S>::Forward(const S* params, ConstMatrixRef<S> obs,
                                       SacActorWorkspace<S>& ws) const {
  net_.Forward(params, obs, ws.net);
}

template <typename S>
void SquashedGaussianActor<S>::Sample(const SacActorWorkspace<S>& ws, ConstMatrixRef<S> eps,
                                      MatrixRef<S> action, RowVectorRef<S> logp) const {
  const auto out = ws.net.output();
  const S lo = static_cast<S>(options_.log_std_min);
  const S half_range = static_cast<S>(0.5 * (options_.log_std_max - options_.log_std_min));
  for (int i = 0; i < ws.batch(); ++i) {
    S lp = 0;
    for (int j = 0; j < act_dim_; ++j) {
      const S log_std = lo + half_range * (std::tanh(out(act_dim_ + j, i)) + S(1));
      const S u = out(j, i) + std::exp(log_std) * eps(j, i);
      action(j, i) = std::tanh(u);
      // log N(u; mu, sigma) = -eps^2 / 2 - log sigma - log(2 pi) / 2, minus log(1 - tanh^2 u).
      lp += S(-0.5) * eps(j, i) * eps(j, i) - log_std - S(kHalfLog2Pi) - LogOneMinusTanhSq(u);
    }
    logp(i) = lp;
  }
}

template <typename S>
void SquashedGaussianActor<S>::Mode(const SacActorWorkspace<S>& ws, MatrixRef<S> action) const {
  action = ws.net.output().topRows(act_dim_).array().tanh().matrix();
}

template <typename S>
void SquashedGaussianActor<S>::Backward(const S* params, SacActorWorkspace<S>& ws,
                                        ConstMatrixRef<S> eps, ConstMatrixRef<S> d_action,
                                        ConstRowVectorRef<S> d_logp, S* grad) const {
  const auto out = ws.net.output();
  const int batch = ws.batch();
  const S lo = static_cast<S>(options_.log_std_min);
  const S half_range = static_cast<S>(0.5 * (options_.log_std_max - options_.log_std_min));
  for (int i = 0; i < batch; ++i) {
    for (int j = 0; j < act_dim_; ++j) {
      const S t = std::tanh(out(act_dim_ + j, i));
      const S std_j = std::exp(lo + half_range * (t + S(1)));
      const S a = std::tanh(out(j, i) + std_j * eps(j, i));
      // dL/du through the action (1 - a^2) and through -log(1 - tanh^2 u), whose derivative is
      // 2 tanh u; u = mu + sigma eps.
      const S d_u = d_action(j, i) * (S(1) - a * a) + d_logp(i) * S(2) * a;
      ws.d_out(j, i) = d_u;
      // log sigma enters u (sigma eps) and log N (-log sigma); then the tanh range map.
      const S d_log_std = d_u * std_j * eps(j, i) - d_logp(i);
      ws.d_out(act_dim_ + j, i) = d_log_std * half_range * (S(1) - t * t);
    }
  }
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, grad);
}

// ---------------------------------------------------------------------------------------------
// Agent

core::Status SacOptions::Validate() const {
  using core::InvalidArgument;
  if (batch_size < 1) return InvalidArgument("algo.batch_size must be >= 1");
  if (!(gamma > 0 && gamma <= 1)) return InvalidArgument("algo.gamma must lie in (0, 1]");
  if (!(cost_gamma > 0 && cost_gamma <= 1))
    return InvalidArgument("algo.cost_gamma must lie in (0, 1]");
  if (!(tau > 0 && tau <= 1)) return InvalidArgument("algo.tau must lie in (0, 1]");
  for (int h : actor.hidden)
    if (h < 1) return InvalidArgument("algo.hidden widths must be positive");
  for (int h : critic_hidden)
    if (h < 1) return InvalidArgument("algo.critic_hidden widths must be positive");
  if (core::Status s = actor_adam.Validate(); !s.ok())
    return InvalidArgument("algo.lr: " + s.message());
  if (core::Status s = critic_adam.Validate(); !s.ok())
    return InvalidArgument("algo.critic_lr: " + s.message());
  if (core::Status s = alpha_adam.Validate(); !s.ok())
    return InvalidArgument("algo.alpha_lr: " + s.message());
  if (!(init_alpha > 0) || !std::isfinite(init_alpha))
    return InvalidArgument("algo.init_alpha must be positive");
  if (distributional) {
    if (num_quantiles < 1 || num_quantiles > 1000)
      return InvalidArgument("algo.num_quantiles must lie in [1, 1000]");
    if (tqc_drop < 0 || tqc_drop >= num_quantiles)
      return InvalidArgument("algo.tqc_drop must lie in [0, algo.num_quantiles)");
    if (!(kappa >= 0) || !std::isfinite(kappa)) return InvalidArgument("algo.kappa must be >= 0");
    if (!(cvar_alpha > 0 && cvar_alpha <= 1))
      return InvalidArgument("risk.alpha must lie in (0, 1]");
  }
  return lagrange.Validate();
}

namespace {

// Weights over sorted atoms: the mean, or the upper-tail CVaR_alpha of a cost.
template <typename S>
Vector<S> AtomWeights(int n, bool cvar, double alpha) {
  const risk::RiskMeasure measure(
      cvar ? risk::RiskOptions{risk::RiskKind::kCvar, risk::Tail::kUpper, alpha}
           : risk::RiskOptions{});
  Vector<double> w(n);
  measure.Weights(n, w.data());
  return w.cast<S>();
}

}  // namespace

template <typename S>
SacAgent<S>::SacAgent(int obs_dim, int act_dim, int num_costs, const SacOptions& options,
                      double cost_budget, std::uint64_t seed)
    : options_(options),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      batch_(options.batch_size),
      cost_budget_(cost_budget),
      rng_(core::Rng(seed).Split("sac_noise")),
      actor_(obs_dim, act_dim, options.actor),
      critic_(obs_dim + options.critic_extra + act_dim,
              risk::QuantileCriticOptions{options.distributional ? options.num_quantiles : 1,
                                          options.critic_hidden, options.critic_activation}),
      actor_params_(Vector<S>::Zero(actor_.num_params())),
      actor_grad_(Vector<S>::Zero(actor_.num_params())),
      critic_grad_(Vector<S>::Zero(critic_.num_params())),
      actor_opt_(actor_.num_params(), options.actor_adam),
      log_alpha_(Vector<double>::Constant(1, std::log(options.init_alpha))),
      alpha_opt_(1, options.alpha_adam),
      target_entropy_(-static_cast<double>(act_dim)) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  // Separate init streams per network, so adding a cost channel changes no other weights.
  const core::Rng root(seed);
  core::Rng actor_rng = root.Split("actor_init");
  actor_.Init(actor_params_, actor_rng);
  const int np = critic_.num_params();
  for (int j = 0; j < 2; ++j) {
    core::Rng r = root.Split("reward_critic_init").Split(static_cast<std::uint64_t>(j));
    reward_params_.emplace_back(Vector<S>::Zero(np));
    critic_.Init(reward_params_.back(), r);
    reward_target_.push_back(reward_params_.back());
    reward_opts_.emplace_back(np, options.critic_adam);
  }
  for (int k = 0; k < num_costs; ++k) {
    core::Rng r = root.Split("cost_critic_init").Split(static_cast<std::uint64_t>(k));
    cost_params_.emplace_back(Vector<S>::Zero(np));
    critic_.Init(cost_params_.back(), r);
    cost_target_.push_back(cost_params_.back());
    cost_opts_.emplace_back(np, options.critic_adam);
    lagrange_.emplace_back(options.lagrange);
  }
  const int n = critic_.num_quantiles(), b = batch_, sa = obs_dim + options.critic_extra + act_dim;
  reward_weights_ = AtomWeights<S>(n, false, 1.0);
  cost_weights_ = AtomWeights<S>(n, options.distributional, options.cvar_alpha);
  scaled_weights_ = Vector<S>::Zero(n);
  actor_ws_ = actor_.MakeWorkspace(b);
  for (auto& ws : critic_ws_) ws = critic_.MakeWorkspace(b);
  obs_ = next_obs_ = Matrix<S>::Zero(obs_dim, b);
  time_ = next_time_ = Matrix<S>::Zero(options.critic_extra, b);
  costs_ = Matrix<S>::Zero(num_costs, b);
  sa_ = sa_next_ = sa_pi_ = Matrix<S>::Zero(sa, b);
  eps_ = next_eps_ = next_action_ = pi_action_ = d_action_ = Matrix<S>::Zero(act_dim, b);
  for (auto& m : next_atoms_) m = Matrix<S>::Zero(n, b);
  pooled_ = Matrix<S>::Zero(2 * n, b);
  const int m = options.distributional ? 2 * n - 2 * options.tqc_drop : 1;
  targets_ = Matrix<S>::Zero(m, b);
  cost_targets_ = d_atoms_ = Matrix<S>::Zero(n, b);
  rewards_ = terminated_ = cost_row_ = next_logp_ = logp_ = d_logp_ = risk_ = RowVector<S>::Zero(b);
  info_.cost_risk = Vector<double>::Zero(num_costs);
  alpha_grad_ = Vector<double>::Zero(1);
}

template <typename S>
double SacAgent<S>::alpha() const {
  return std::exp(log_alpha_(0));
}

template <typename S>
void SacAgent<S>::DrawNoise(MatrixRef<S> eps) {
  for (Eigen::Index j = 0; j < eps.cols(); ++j)
    for (Eigen::Index i = 0; i < eps.rows(); ++i) eps(i, j) = static_cast<S>(rng_.Normal());
}

template <typename S>
void SacAgent<S>::LoadBatch(const core::ReplayBatch& batch) {
  TS_CHECK_EQ(batch.obs.cols(), batch_);
  const int extra = options_.critic_extra;
  TS_CHECK_EQ(batch.obs.rows(), obs_dim_ + extra);
  obs_ = batch.obs.topRows(obs_dim_).template cast<S>();
  next_obs_ = batch.next_obs.topRows(obs_dim_).template cast<S>();
  time_ = batch.obs.bottomRows(extra).template cast<S>();
  next_time_ = batch.next_obs.bottomRows(extra).template cast<S>();
  costs_ = batch.costs.cast<S>();
  rewards_ = batch.rewards.cast<S>();
  terminated_ = batch.terminated.cast<S>();
  sa_.topRows(obs_dim_ + extra) = batch.obs.template cast<S>();
  sa_.bottomRows(act_dim_) = batch.actions.cast<S>();
}

template <typename S>
double SacAgent<S>::UpdateRewardCritics() {
  const S alpha = static_cast<S>(this->alpha()), gamma = options_.gamma;
  // Targets from the target nets at (s', a'), a' ~ pi(.|s').
  for (int j = 0; j < 2; ++j) {
    critic_.Forward(reward_target_[j].data(), sa_next_, critic_ws_[0]);
    next_atoms_[j] = critic_ws_[0].output();
  }
  if (options_.distributional)
    TruncatedMixtureTargets<S>(rewards_, terminated_, next_atoms_[0], next_atoms_[1], next_logp_,
                               alpha, gamma, options_.tqc_drop, pooled_, targets_);
  else
    SoftTdTargets<S>(rewards_, terminated_, next_atoms_[0], next_atoms_[1], next_logp_, alpha,
                     gamma, targets_);
  // One regression step per net on the shared targets.
  double loss = 0;
  for (int j = 0; j < 2; ++j) {
    critic_.Forward(reward_params_[j].data(), sa_, critic_ws_[0]);
    if (options_.distributional)
      loss += risk::QuantileHuberLoss<S>(critic_ws_[0].output(), targets_,
                                         static_cast<S>(options_.kappa), d_atoms_);
    else
      loss += SquaredTdLoss<S>(critic_ws_[0].output(), targets_, d_atoms_);
    critic_.Backward(reward_params_[j].data(), d_atoms_, critic_ws_[0], critic_grad_.data());
    reward_opts_[j].Step(reward_params_[j], critic_grad_);
  }
  return loss;
}

template <typename S>
double SacAgent<S>::UpdateCostCritics() {
  double loss = 0;
  for (int k = 0; k < num_costs(); ++k) {
    // y_c = c + gamma_c (1 - done) Cbar(s', a'), atom by atom.
    critic_.Forward(cost_target_[k].data(), sa_next_, critic_ws_[0]);
    cost_row_ = costs_.row(k);
    risk::TdTargets<S>(cost_row_, terminated_, critic_ws_[0].output(), options_.cost_gamma,
                       cost_targets_);
    critic_.Forward(cost_params_[k].data(), sa_, critic_ws_[0]);
    if (options_.distributional)
      loss += risk::QuantileHuberLoss<S>(critic_ws_[0].output(), cost_targets_,
                                         static_cast<S>(options_.kappa), d_atoms_);
    else
      loss += SquaredTdLoss<S>(critic_ws_[0].output(), cost_targets_, d_atoms_);
    critic_.Backward(cost_params_[k].data(), d_atoms_, critic_ws_[0], critic_grad_.data());
    cost_opts_[k].Step(cost_params_[k], critic_grad_);
  }
  return loss;
}

template <typename S>
void SacAgent<S>::CostRisk(int k, ConstMatrixRef<S> obs, ConstMatrixRef<S> action,
                           RowVectorRef<S> risk, Matrix<S>* d_action) {
  const int batch = static_cast<int>(obs.cols());
  TS_CHECK_LE(batch, batch_);
  sa_pi_.topLeftCorner(obs_dim_, batch) = obs;
  sa_pi_.middleRows(obs_dim_, options_.critic_extra).leftCols(batch) = time_.leftCols(batch);
  sa_pi_.bottomLeftCorner(act_dim_, batch) = action;
  auto& ws = critic_ws_[0];
  critic_.Forward(cost_params_[k].data(), sa_pi_.leftCols(batch), ws);
  // R = w . atoms per column; dR/datoms = w for every sample.
  risk.noalias() = cost_weights_.transpose() * ws.output();
  if (!d_action) return;
  d_atoms_.leftCols(batch).colwise() = cost_weights_;
  critic_.Backward(cost_params_[k].data(), d_atoms_.leftCols(batch), ws, nullptr, true);
  *d_action = ws.net.d_input.bottomLeftCorner(act_dim_, batch);
}

template <typename S>
double SacAgent<S>::ActorLoss(const S* params, ConstMatrixRef<S> obs, ConstMatrixRef<S> eps,
                              S* grad, ActorLossInfo* info) {
  const int batch = static_cast<int>(obs.cols());
  TS_CHECK_LE(batch, batch_);
  const int k_count = num_costs();
  // a~ = tanh(mu + sigma eps), log pi(a~|s).
  actor_.Forward(params, obs, actor_ws_);
  auto action = pi_action_.leftCols(batch);
  auto logp = logp_.head(batch);
  actor_.Sample(actor_ws_, eps, action, logp);
  sa_pi_.topLeftCorner(obs_dim_, batch) = obs;
  sa_pi_.middleRows(obs_dim_, options_.critic_extra).leftCols(batch) = time_.leftCols(batch);
  sa_pi_.bottomLeftCorner(act_dim_, batch) = action;
  const auto sa = sa_pi_.leftCols(batch);
  const double alpha = this->alpha();
  double lambda_sum = 0;
  for (int k = 0; k < k_count; ++k) lambda_sum += lagrange_[k].value();
  const double norm = options_.normalize_lagrangian ? 1.0 + lambda_sum : 1.0;
  const S scale = static_cast<S>(1.0 / (batch * norm));  // d(mean / norm) per sample
  double loss = alpha * logp.template cast<double>().sum();
  auto d_action = d_action_.leftCols(batch);
  d_action.setZero();
  auto d_atoms = d_atoms_.leftCols(batch);
  // Reward term -Q_r: min of the twin critics (sac-lag) or the mean of all their atoms (wcsac).
  for (int j = 0; j < 2; ++j) critic_.Forward(reward_params_[j].data(), sa, critic_ws_[j]);
  auto per_sample = risk_.head(batch);  // (1 x B)
  for (int j = 0; j < 2; ++j) {
    const auto atoms = critic_ws_[j].output();
    if (options_.distributional) {
      per_sample.noalias() = reward_weights_.transpose() * atoms;  // the mean of net j's atoms
      loss -= 0.5 * per_sample.template cast<double>().sum();
      // Scaled into a plain vector first: colwise() = of an expression would allocate.
      scaled_weights_ = -S(0.5) * scale * reward_weights_;
      d_atoms.colwise() = scaled_weights_;
    } else {
      const auto other = critic_ws_[1 - j].output();
      for (int i = 0; i < batch; ++i) {
        // Ties go to net 0, so exactly one net receives each sample's gradient.
        const bool chosen = j == 0 ? atoms(0, i) <= other(0, i) : atoms(0, i) < other(0, i);
        d_atoms(0, i) = chosen ? -scale : S(0);
        if (chosen) loss -= atoms(0, i);
      }
    }
    critic_.Backward(reward_params_[j].data(), d_atoms, critic_ws_[j], nullptr, true);
    d_action += critic_ws_[j].net.d_input.bottomLeftCorner(act_dim_, batch);
  }
  // Cost terms +lambda_k R_k.
  if (info && info->cost_risk.size() != k_count) info->cost_risk.resize(k_count);
  auto& ws = critic_ws_[0];
  for (int k = 0; k < k_count; ++k) {
    critic_.Forward(cost_params_[k].data(), sa, ws);
    per_sample.noalias() = cost_weights_.transpose() * ws.output();  // R_k per sample
    const double risk_sum = per_sample.template cast<double>().sum();
    if (info) info->cost_risk(k) = risk_sum / batch;
    const double lambda = lagrange_[k].value();
    if (lambda == 0) continue;
    loss += lambda * risk_sum;
    scaled_weights_ = static_cast<S>(lambda) * scale * cost_weights_;
    d_atoms.colwise() = scaled_weights_;
    critic_.Backward(cost_params_[k].data(), d_atoms, ws, nullptr, true);
    d_action += ws.net.d_input.bottomLeftCorner(act_dim_, batch);
  }
  if (info) info->mean_logp = logp.template cast<double>().sum() / batch;
  if (grad) {
    auto d_logp = d_logp_.head(batch);
    d_logp.setConstant(static_cast<S>(alpha) * scale);
    actor_.Backward(params, actor_ws_, eps, d_action, d_logp, grad);
  }
  return loss / (batch * norm);
}

template <typename S>
SacStats SacAgent<S>::Update(const core::ReplayBatch& batch) {
  SacStats stats;
  stats.alpha = alpha();
  LoadBatch(batch);
  // a' ~ pi(.|s') for every target.
  actor_.Forward(actor_params_.data(), next_obs_, actor_ws_);
  DrawNoise(next_eps_);
  actor_.Sample(actor_ws_, next_eps_, next_action_, next_logp_);
  sa_next_.topRows(obs_dim_) = next_obs_;
  sa_next_.middleRows(obs_dim_, options_.critic_extra) = next_time_;
  sa_next_.bottomRows(act_dim_) = next_action_;
  // Critics (eqs. 5-6; quantile Huber for wcsac).
  stats.q_loss = UpdateRewardCritics();
  stats.cost_q_loss = UpdateCostCritics();
  // Actor (eq. 7 plus the Lagrangian terms), against the updated critics.
  DrawNoise(eps_);
  ActorLossInfo& info = info_;
  stats.actor_loss = ActorLoss(actor_params_.data(), obs_, eps_, actor_grad_.data(), &info);
  actor_opt_.Step(actor_params_, actor_grad_);
  stats.entropy = -info.mean_logp;
  // Temperature (eq. 18), with the log-probabilities of the actor step.
  if (options_.autotune_alpha) {
    TemperatureLoss(log_alpha_(0), info.mean_logp, target_entropy_, alpha_grad_.data());
    alpha_opt_.Step(log_alpha_, alpha_grad_);
  }
  // Multipliers (lagrange.method) on R_k - d_step.
  if (options_.step_dual)
    for (int k = 0; k < num_costs(); ++k) lagrange_[k].Update(info.cost_risk(k), cost_budget_);
  if (num_costs() > 0) {
    stats.cost_risk = info.cost_risk(0);
    stats.lambda = lagrange_[0].value();
  }
  // Target networks.
  const S tau = options_.tau;
  for (int j = 0; j < 2; ++j) PolyakUpdate<S>(tau, reward_params_[j], reward_target_[j]);
  for (int k = 0; k < num_costs(); ++k) PolyakUpdate<S>(tau, cost_params_[k], cost_target_[k]);
  return stats;
}

template class SquashedGaussianActor<float>;
template class SquashedGaussianActor<double>;
template class SacAgent<float>;
template class SacAgent<double>;

}  // namespace tailsafe::algos
