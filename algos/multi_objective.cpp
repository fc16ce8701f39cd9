#include "algos/multi_objective.h"

#include <cmath>

#include "core/check.h"
#include "core/rollout.h"
#include "envs/weight_conditioned.h"

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;
using core::Vector;

std::vector<std::pair<const char*, MultiObjectiveOptions::Scale>> OptionChoices(
    MultiObjectiveOptions::Scale) {
  using S = MultiObjectiveOptions::Scale;
  return {{"running", S::kRunning}, {"rollout", S::kRollout}, {"none", S::kNone}};
}

core::Status MultiObjectiveOptions::Validate(int num_rewards) const {
  if (num_rewards >= 0 && num_rewards < 2)
    return core::InvalidArgument("the task has " + std::to_string(num_rewards) +
                                 " reward channels; a multi-objective learner needs at least 2");
  if (weights.size() == 1)
    return core::InvalidArgument("mo.weights: give one weight per reward channel (at least 2)");
  if (!weights.empty()) {
    if (num_rewards >= 0 && static_cast<int>(weights.size()) != num_rewards)
      return core::InvalidArgument("mo.weights has " + std::to_string(weights.size()) +
                                   " entries, the task has " + std::to_string(num_rewards) +
                                   " reward channels");
    double sum = 0;
    for (double w : weights) {
      if (!(w >= 0) || !std::isfinite(w))
        return core::InvalidArgument("mo.weights: every weight must be finite and >= 0");
      sum += w;
    }
    if (std::abs(sum - 1) > 1e-6)
      return core::InvalidArgument("mo.weights must sum to 1 (the simplex), they sum to " +
                                   std::to_string(sum));
  }
  if (front_points < 2 || front_points > 101)
    return core::InvalidArgument("mo.front_points must lie in [2, 101]");
  return core::Status::Ok();
}

std::vector<double> MultiObjectiveOptions::Resolved(int num_rewards) const {
  if (!weights.empty()) return weights;
  return std::vector<double>(static_cast<std::size_t>(num_rewards), 1.0 / num_rewards);
}

namespace {
// Compositions of `left` divisions into the remaining channels, w_0 descending.
void Lattice(int m, int divisions, int left, std::vector<double>* w,
             std::vector<std::vector<double>>* out) {
  const std::size_t i = w->size();
  if (static_cast<int>(i) == m - 1) {
    w->push_back(static_cast<double>(left) / divisions);
    out->push_back(*w);
    w->pop_back();
    return;
  }
  for (int k = left; k >= 0; --k) {
    w->push_back(static_cast<double>(k) / divisions);
    Lattice(m, divisions, left - k, w, out);
    w->pop_back();
  }
}
}  // namespace

std::vector<std::vector<double>> MoFrontWeights(int num_rewards, int front_points) {
  std::vector<std::vector<double>> out;
  std::vector<double> w;
  Lattice(num_rewards, front_points - 1, front_points - 1, &w, &out);
  return out;
}

MoPpoLag::MoPpoLag(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
                   const DualOptions& dual, const MultiObjectiveOptions& mo, std::uint64_t seed)
    : PpoLagrangian(std::move(envs), options, dual, seed),
      mo_(mo),
      m_(venv_.spec().num_rewards()),
      critic_(core::MlpSpec{venv_.spec().obs_dim + critic_extra(), options.net.critic_hidden, 1,
                            options.net.critic_activation, core::Activation::kIdentity}),
      return_stats_(std::max(1, m_)) {
  const core::Status s = mo.Validate(m_);
  TS_CHECK(s.ok()) << s.ToString();
  const std::vector<double> w = mo.Resolved(m_);
  fixed_w_ = Eigen::Map<const Vector<double>>(w.data(), m_).cast<float>();
  if (mo.conditioned)
    for (int e = 0; e < venv_.num_envs(); ++e) {
      auto* c = dynamic_cast<envs::WeightConditioned*>(&venv_.env(e));
      TS_CHECK(c != nullptr) << "mo.conditioned: the envs must be envs::WeightConditioned";
      conditioned_.push_back(c);
    }
  // Value heads as the scalar critics' (CleanRL): orthogonal, gains sqrt(2) and 1.
  const core::InitOptions init{core::InitScheme::kOrthogonal, 1.4142135623730951, 1.0};
  for (int i = 0; i < m_; ++i) {
    core::Rng r = rng_.Split("reward_channel_critic_init").Split(static_cast<std::uint64_t>(i));
    params_.push_back(Vector<float>::Zero(critic_.num_params()));
    critic_.Init(params_.back(), r, init);
    opts_.emplace_back(critic_.num_params(), options.net.critic_adam);
  }
  grad_ = Vector<float>::Zero(critic_.num_params());
  const int size = rollout_.size(), n = options.num_envs;
  for (auto* rows : {&rewards_, &values_, &boot_, &adv_, &ret_})
    rows->assign(static_cast<std::size_t>(m_), RowVector<float>::Zero(size));
  last_.assign(static_cast<std::size_t>(m_), RowVector<float>::Zero(n));
  col_w_ = Matrix<float>::Zero(m_, size);
  return_batch_ = Matrix<double>::Zero(m_, size);
  ws_ = critic_.MakeWorkspace(n);
  mb_ws_ = critic_.MakeWorkspace(options.minibatch_size);
  mb_obs_ = Matrix<float>::Zero(critic_.input_dim(), options.minibatch_size);
  mb_target_ = d_v_ = RowVector<float>::Zero(options.minibatch_size);
}

double MoPpoLag::channel_scale(int i) const { return std::sqrt(return_stats_.var()(i) + 1e-8); }

void MoPpoLag::ScaleLearningRates(double scale) {
  PpoLagrangian::ScaleLearningRates(scale);
  for (core::Adam<float>& o : opts_) o.options().lr = scale * options_.net.critic_adam.lr;
}

void MoPpoLag::EvaluateCritics(const Matrix<float>& obs, Slot slot, int col) {
  PpoLagrangian::EvaluateCritics(obs, slot, col);
  const int n = static_cast<int>(obs.cols());
  for (int i = 0; i < m_; ++i) {
    critic_.Forward(params_[i].data(), obs, ws_);
    switch (slot) {
      case Slot::kRollout:
        values_[i].segment(col, n) = ws_.output();
        break;
      case Slot::kBootstrap:
        boot_[i].segment(col, n) = ws_.output();
        break;
      case Slot::kLast:
        last_[i] = ws_.output();
        break;
    }
  }
}

void MoPpoLag::OnStep(int col, int env) {
  const envs::VectorStepOutput& out = step_output();
  for (int i = 0; i < m_; ++i) rewards_[i](col) = out.reward_channels(i, env);
  col_w_.col(col) = mo_.conditioned ? conditioned_[env]->step_weights() : fixed_w_;
}

void MoPpoLag::AfterAdvantages() {
  core::GaeInput in;
  in.num_steps = options_.steps_per_env;
  in.num_envs = options_.num_envs;
  in.terminated = rollout_.terminated.data();
  in.truncated = rollout_.truncated.data();
  const auto gamma = static_cast<float>(options_.gamma);
  const auto lambda = static_cast<float>(options_.gae_lambda);
  for (int i = 0; i < m_; ++i) {
    in.rewards = rewards_[i].data();
    in.values = values_[i].data();
    in.bootstrap_values = boot_[i].data();
    in.last_values = last_[i].data();
    core::ComputeGae(in, gamma, lambda, adv_[i].data(), ret_[i].data());
  }
  if (mo_.channel_scale == MultiObjectiveOptions::Scale::kRunning) {
    for (int i = 0; i < m_; ++i) return_batch_.row(i) = ret_[i].cast<double>();
    return_stats_.Update(return_batch_);
  }
  // A = sum_i w_i (A_i - mean A_i) / s_i, column by column with that column's w.
  RowVector<float>& mixed = rollout_.advantages;
  mixed.setZero();
  for (int i = 0; i < m_; ++i) {
    RowVector<float>& a = adv_[i];
    float scale = 1;
    switch (mo_.channel_scale) {
      case MultiObjectiveOptions::Scale::kRunning:
        a.array() -= a.mean();
        scale = static_cast<float>(channel_scale(i));
        break;
      case MultiObjectiveOptions::Scale::kRollout: {
        a.array() -= a.mean();
        scale = std::sqrt(a.squaredNorm() / static_cast<float>(a.size()) + 1e-8f);
        break;
      }
      case MultiObjectiveOptions::Scale::kNone:
        break;
    }
    mixed.array() += col_w_.row(i).array() * a.array() / scale;
  }
  OnPolicyTrainer::AfterAdvantages();
}

PpoStepStats MoPpoLag::UpdateMinibatch(const int* idx) {
  PpoStepStats st = PpoLagrangian::UpdateMinibatch(idx);
  // The channel critics: regression on their lambda-returns (as the scalar critics, ppo_update.h).
  const int b = options_.minibatch_size;
  for (int j = 0; j < b; ++j) mb_obs_.col(j) = rollout_.critic_obs.col(idx[j]);
  for (int i = 0; i < m_; ++i) {
    for (int j = 0; j < b; ++j) mb_target_(j) = ret_[i](idx[j]);
    st.value_loss +=
        FitValueStep(critic_, params_[i], opts_[i], mb_obs_, mb_target_,
                     static_cast<float>(options_.update.max_grad_norm), mb_ws_, grad_, d_v_);
  }
  return st;
}

std::string MoPpoLag::CheckOwnFinite() {
  for (int i = 0; i < m_; ++i)
    if (!AllFinite(params_[i].data(), params_[i].size()))
      return "non-finite reward-channel critic (" + std::to_string(i) + ")";
  return "";
}

void MoPpoLag::AppendTensors(std::vector<core::TensorRef>* t) {
  for (int i = 0; i < m_; ++i)
    t->push_back(core::TensorRef::F32("reward_critic/" + std::to_string(i) + "/params",
                                      params_[i].data(), params_[i].size()));
  return_stats_.AppendTensors("reward_critic/return_stats", t);
}

void MoPpoLag::SaveOwnState(core::StateWriter& w) {
  PpoLagrangian::SaveOwnState(w);
  w(params_, opts_, return_stats_);
}

void MoPpoLag::LoadOwnState(core::StateReader& r) {
  PpoLagrangian::LoadOwnState(r);
  r(params_, opts_, return_stats_);
}

}  // namespace tailsafe::algos
