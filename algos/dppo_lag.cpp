#include "algos/dppo_lag.h"

#include <algorithm>

#include "core/check.h"

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;
using core::Vector;

int RiskWindow(const DistributionalOptions& dist) {
  const risk::RiskOptions& c = dist.constraint;
  const bool tail = c.kind == risk::RiskKind::kCvar || c.kind == risk::RiskKind::kVar;
  return tail ? TailWindow(dist.window, c.alpha) : std::max(1, dist.window);
}

OnPolicyOptions DppoLag::Defaults() {
  OnPolicyOptions o;
  o.cost_gamma = 1.0;
  return o;
}

DppoLag::DppoLag(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
                 const DualOptions& dual, const DistributionalOptions& dist, std::uint64_t seed)
    : PpoLagrangian(std::move(envs), options, dual, seed),
      dist_(CheckedOptions(dist)),
      qcritics_(venv_.spec().obs_dim + critic_extra(), num_costs(), dist, options.net.critic_adam,
                options.minibatch_size, rng_),
      objective_(dist.objective),
      constraint_(dist.constraint),
      objective_adv_(objective_, qcritics_.num_quantiles()),
      constraint_adv_(constraint_, qcritics_.num_quantiles()),
      risk_window_(RiskWindow(dist), num_costs()) {
  const int k = num_costs(), n = options.num_envs, q = qcritics_.num_quantiles();
  const int size = rollout_.size();
  adv_row_ = channel_row_ = prefix_row_ = RowVector<float>::Zero(size);
  for (int c = 0; c <= k; ++c) {
    atoms_.push_back(Matrix<float>::Zero(q, size));
    boot_atoms_.push_back(Matrix<float>::Zero(q, size));
    last_atoms_.push_back(Matrix<float>::Zero(q, n));
    targets_.push_back(Matrix<float>::Zero(q, size));
  }
  q_ws_ = qcritics_.critic().MakeWorkspace(n);
  eval_q_ws_ = qcritics_.critic().MakeWorkspace(1);
  cost_prefix_ = Matrix<float>::Zero(k, size);
}

void DppoLag::ScaleLearningRates(double scale) {
  PpoLagrangian::ScaleLearningRates(scale);
  qcritics_.ScaleLearningRates(scale);
}

// The means of the quantile critics are the values; their atoms go to column col of the slot's
// atom matrices.
void DppoLag::EvaluateCritics(const Matrix<float>& obs, Slot slot, int col) {
  std::vector<Matrix<float>>& at = slot == Slot::kRollout     ? atoms_
                                   : slot == Slot::kBootstrap ? boot_atoms_
                                                              : last_atoms_;
  const risk::QuantileCritic<float>& q = qcritics_.critic();
  const int n = static_cast<int>(obs.cols());
  q.Forward(qcritics_.reward_params().data(), obs, q_ws_);
  at[0].middleCols(col, n) = q_ws_.output();
  value_row_ = q_ws_.output().colwise().mean();
  for (int c = 0; c < num_costs(); ++c) {
    q.Forward(qcritics_.cost_params(c).data(), obs, q_ws_);
    at[1 + c].middleCols(col, n) = q_ws_.output();
    cost_value_rows_.row(c) = q_ws_.output().colwise().mean();
  }
}

// The cost accrued before this step (the episode-reference risk advantages).
void DppoLag::OnStep(int col, int env) {
  cost_prefix_.col(col) = episode_channel_cost_.col(env).cast<float>();
}

void DppoLag::AfterAdvantages() {
  QuantileTargets();
  ApplyRiskAdvantages();
  // Then the base's step on the risk advantages (algo.zero_cost_free_advantages).
  OnPolicyTrainer::AfterAdvantages();
}

// Atom-wise lambda-returns of every quantile critic (risk/quantile.h), from this epoch's atoms.
void DppoLag::QuantileTargets() {
  risk::QuantileRolloutInput in;
  in.num_steps = options_.steps_per_env;
  in.num_envs = options_.num_envs;
  in.terminated = rollout_.terminated.data();
  in.truncated = rollout_.truncated.data();
  for (std::size_t c = 0; c < atoms_.size(); ++c) {
    if (c == 0)
      channel_row_ = rollout_.rewards;
    else
      channel_row_ = rollout_.costs.row(static_cast<Eigen::Index>(c) - 1);
    in.rewards = channel_row_.data();
    in.atoms = &atoms_[c];
    in.bootstrap_atoms = &boot_atoms_[c];
    in.last_atoms = &last_atoms_[c];
    const float gamma = c == 0 ? options_.gamma : options_.cost_gamma;
    const float lambda = c == 0 ? options_.gae_lambda : options_.cost_lambda;
    risk::QuantileLambdaReturns(in, gamma, lambda, &targets_[c]);
  }
}

// Risk advantages (distributional.h) in place of the ordinary ones, per channel: psi of the
// realised sums, completed by the critics' laws only where an episode outlives the rollout.
void DppoLag::ApplyRiskAdvantages() {
  RiskRolloutInput in;
  in.num_steps = options_.steps_per_env;
  in.num_envs = options_.num_envs;
  in.terminated = rollout_.terminated.data();
  in.truncated = rollout_.truncated.data();
  // Read by the episode form only; at the precision of the float critics it acts on.
  in.psi_lambda = static_cast<float>(dist_.psi_lambda);
  if (!objective_adv_.is_mean()) {
    channel_row_ = rollout_.rewards;
    in.values = channel_row_.data();
    in.atoms = &atoms_[0], in.bootstrap_atoms = &boot_atoms_[0], in.last_atoms = &last_atoms_[0];
    in.gamma = options_.gamma;
    objective_adv_.ApplyRollout(in, nullptr, nullptr, adv_row_);
    rollout_.advantages = adv_row_;
  }
  if (constraint_adv_.is_mean()) return;
  for (int c = 0; c < qcritics_.num_costs(); ++c) {
    channel_row_ = rollout_.costs.row(c);
    in.values = channel_row_.data();
    in.atoms = &atoms_[1 + c], in.bootstrap_atoms = &boot_atoms_[1 + c],
    in.last_atoms = &last_atoms_[1 + c];
    // Episode reference: the empirical law of the channel's window of episode costs (falls back
    // to the critic's law until the first episode has finished).
    const bool episode =
        dist_.cost_reference == DistributionalOptions::Reference::kEpisode && !risk_window_.empty();
    if (episode) {
      sorted_window_.assign(risk_window_.costs(c).begin(), risk_window_.costs(c).end());
      std::sort(sorted_window_.begin(), sorted_window_.end());
      if (!episode_adv_ || episode_adv_->num_atoms() != static_cast<int>(sorted_window_.size()))
        episode_adv_ =
            std::make_unique<RiskAdvantage>(constraint_, static_cast<int>(sorted_window_.size()));
      prefix_row_ = cost_prefix_.row(c);
      in.gamma = 1;  // the episode cost the limit bounds is undiscounted
      episode_adv_->ApplyRollout(in, sorted_window_.data(), &prefix_row_, adv_row_);
    } else {
      in.gamma = options_.cost_gamma;
      constraint_adv_.ApplyRollout(in, nullptr, nullptr, adv_row_);
    }
    rollout_.cost_advantages.row(c) = adv_row_;
  }
}

// rho_con of each channel's last `risk.window` episode costs (distributional.h), J_c,k until the
// first episode has finished.
void DppoLag::EstimateConstraints(Vector<double>& estimate) {
  PpoLagrangian::EstimateConstraints(estimate);
  if (risk_window_.empty()) return;
  for (int c = 0; c < num_costs(); ++c) {
    const std::vector<double> w(risk_window_.costs(c).begin(), risk_window_.costs(c).end());
    Vector<double> grad(static_cast<Eigen::Index>(w.size()));
    const auto est =
        constraint_.OfSamples(Eigen::Map<const Vector<double>>(w.data(), grad.size()), grad);
    TS_CHECK(est.ok()) << est.status().ToString();
    estimate(c) = est.value();
  }
}

PpoStepStats DppoLag::UpdateMinibatch(const int* idx) {
  // Thread 0: actor and reward critic; thread 1: cost critics (about equal work).
  const bool parallel = update_pool_.size() >= 2;
  double losses[2] = {0, 0};
  PpoStepStats st;
  auto job = [&](int t) {
    using Part = QuantileCriticSet::Part;
    if (t == 0) {
      st = ac_.ActorMinibatch(rollout_, idx, options_.minibatch_size, lambdas_, options_.update);
      losses[0] = qcritics_.FitMinibatch(rollout_.critic_obs, targets_, idx,
                                         options_.minibatch_size, options_.update.max_grad_norm,
                                         parallel ? Part::kReward : Part::kAll);
    } else if (t == 1) {
      losses[1] =
          qcritics_.FitMinibatch(rollout_.critic_obs, targets_, idx, options_.minibatch_size,
                                 options_.update.max_grad_norm, Part::kCosts);
    }
  };
  update_pool_.Run(job);
  st.value_loss = losses[0] + losses[1];  // the actor step reports no value loss
  return st;
}

std::string DppoLag::CheckOwnFinite() {
  auto finite = [](const Vector<float>& v) { return AllFinite(v.data(), v.size()); };
  bool ok = finite(qcritics_.reward_params());
  for (int c = 0; c < qcritics_.num_costs(); ++c) ok = ok && finite(qcritics_.cost_params(c));
  return ok ? "" : "non-finite quantile critic";
}

std::vector<double> DppoLag::CriticAtoms(const Vector<float>& obs, int channel, double tau) {
  TS_CHECK(channel >= 0 && channel <= qcritics_.num_costs());
  eval_obs_.col(0) = obs;
  if (options_.normalize_obs) normalizer_.Normalize(eval_obs_, false);
  CriticInputAt(eval_obs_, tau, eval_critic_obs_);
  const Vector<float>& params =
      channel == 0 ? qcritics_.reward_params() : qcritics_.cost_params(channel - 1);
  qcritics_.critic().Forward(params.data(), eval_critic_obs_, eval_q_ws_);
  std::vector<double> atoms(qcritics_.num_quantiles());
  for (int i = 0; i < qcritics_.num_quantiles(); ++i) atoms[i] = eval_q_ws_.output()(i, 0);
  return atoms;
}

void DppoLag::AppendTensors(std::vector<core::TensorRef>* t) {
  t->push_back(core::TensorRef::F32("quantile_critic/reward/params",
                                    qcritics_.reward_params().data(),
                                    qcritics_.reward_params().size()));
  for (int c = 0; c < qcritics_.num_costs(); ++c)
    t->push_back(core::TensorRef::F32(tensor::kQuantileCost + std::to_string(c) + "/params",
                                      qcritics_.cost_params(c).data(),
                                      qcritics_.cost_params(c).size()));
}

void DppoLag::SaveOwnState(core::StateWriter& w) {
  PpoLagrangian::SaveOwnState(w);
  w(risk_window_, qcritics_);
}

void DppoLag::LoadOwnState(core::StateReader& r) {
  PpoLagrangian::LoadOwnState(r);
  r(risk_window_, qcritics_);
}

}  // namespace tailsafe::algos
