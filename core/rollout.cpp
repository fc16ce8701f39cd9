#include "core/rollout.h"

#include <cmath>

#include "core/check.h"

namespace tailsafe::core {

void ComputeGae(const GaeInput& in, float gamma, float lambda, float* advantages, float* returns) {
  const int n = in.num_envs;
  for (int e = 0; e < n; ++e) {
    float next_adv = 0;  // A_{t+1}
    for (int t = in.num_steps - 1; t >= 0; --t) {
      const int i = t * n + e;
      const bool last = t == in.num_steps - 1;
      float next_value;
      if (in.terminated[i])
        next_value = 0;
      else if (in.truncated[i])
        next_value = in.bootstrap_values[i];
      else
        next_value = last ? in.last_values[e] : in.values[i + n];
      const float delta = in.rewards[i] + gamma * next_value - in.values[i];
      const bool ended = in.terminated[i] || in.truncated[i];
      const float adv = delta + (ended ? 0.0f : gamma * lambda * next_adv);
      advantages[i] = adv;
      returns[i] = adv + in.values[i];
      next_adv = adv;
    }
  }
}

void DiscountedReturns(int num_steps, int num_envs, const float* rewards, const std::uint8_t* ended,
                       float gamma, float* out) {
  for (int e = 0; e < num_envs; ++e) {
    float next = 0;
    for (int t = num_steps - 1; t >= 0; --t) {
      const int i = t * num_envs + e;
      next = rewards[i] + (ended[i] ? 0.0f : gamma * next);
      out[i] = next;
    }
  }
}

void NormalizeAdvantages(Eigen::Ref<RowVector<float>, 0, Eigen::InnerStride<>> adv,
                         bool center_only, float eps) {
  if (adv.size() == 0) return;
  const double mean = adv.cast<double>().mean();
  adv.array() -= static_cast<float>(mean);
  if (center_only || adv.size() < 2) return;
  // Sample standard deviation (n - 1), as in the PPO implementations (torch.std).
  const double var = adv.cast<double>().squaredNorm() / (adv.size() - 1);
  adv /= static_cast<float>(std::sqrt(var) + eps);
}

RolloutBuffer::RolloutBuffer(const RolloutSpec& spec) : spec_(spec) {
  TS_CHECK(spec.num_steps > 0 && spec.num_envs > 0 && spec.obs_dim > 0 && spec.act_dim > 0);
  const int n = size(), k = spec.num_costs;
  obs = Matrix<float>::Zero(spec.obs_dim, n);
  critic_obs = Matrix<float>::Zero(spec.obs_dim + spec.critic_extra, n);
  raw_actions = Matrix<float>::Zero(spec.act_dim, n);
  old_dist = Matrix<float>::Zero(spec.dist_dim, n);
  logp = RowVector<float>::Zero(n);
  rewards = RowVector<float>::Zero(n);
  costs = Matrix<float>::Zero(k, n);
  values = RowVector<float>::Zero(n);
  cost_values = Matrix<float>::Zero(k, n);
  bootstrap_values = RowVector<float>::Zero(n);
  bootstrap_cost_values = Matrix<float>::Zero(k, n);
  terminated.assign(n, 0);
  truncated.assign(n, 0);
  last_values = Vector<float>::Zero(spec.num_envs);
  last_cost_values = Matrix<float>::Zero(k, spec.num_envs);
  advantages = RowVector<float>::Zero(n);
  returns = RowVector<float>::Zero(n);
  cost_advantages = Matrix<float>::Zero(k, n);
  cost_returns = Matrix<float>::Zero(k, n);
  cost_row_ = cost_value_row_ = cost_boot_row_ = cost_adv_row_ = cost_ret_row_ =
      RowVector<float>::Zero(n);
  last_cost_row_ = Vector<float>::Zero(spec.num_envs);
}

void RolloutBuffer::ComputeAdvantages(float gamma, float lambda, float cost_gamma,
                                      float cost_lambda) {
  GaeInput in{spec_.num_steps,         spec_.num_envs,    rewards.data(),   values.data(),
              bootstrap_values.data(), terminated.data(), truncated.data(), last_values.data()};
  ComputeGae(in, gamma, lambda, advantages.data(), returns.data());
  // Cost channels are rows of (K x T*N) matrices: copy each into contiguous scratch.
  for (int k = 0; k < spec_.num_costs; ++k) {
    cost_row_ = costs.row(k);
    cost_value_row_ = cost_values.row(k);
    cost_boot_row_ = bootstrap_cost_values.row(k);
    last_cost_row_ = last_cost_values.row(k).transpose();
    GaeInput c{spec_.num_steps,       spec_.num_envs,    cost_row_.data(), cost_value_row_.data(),
               cost_boot_row_.data(), terminated.data(), truncated.data(), last_cost_row_.data()};
    ComputeGae(c, cost_gamma, cost_lambda, cost_adv_row_.data(), cost_ret_row_.data());
    cost_advantages.row(k) = cost_adv_row_;
    cost_returns.row(k) = cost_ret_row_;
  }
}

void ReplayBatch::Resize(const ReplaySpec& spec, int batch) {
  obs.resize(spec.obs_dim, batch);
  actions.resize(spec.act_dim, batch);
  next_obs.resize(spec.obs_dim, batch);
  costs.resize(spec.num_costs, batch);
  rewards.resize(batch);
  terminated.resize(batch);
}

ReplayBuffer::ReplayBuffer(const ReplaySpec& spec) : spec_(spec) {
  TS_CHECK(spec.capacity > 0 && spec.obs_dim > 0 && spec.act_dim > 0);
  obs_ = Matrix<float>::Zero(spec.obs_dim, spec.capacity);
  actions_ = Matrix<float>::Zero(spec.act_dim, spec.capacity);
  next_obs_ = Matrix<float>::Zero(spec.obs_dim, spec.capacity);
  costs_ = Matrix<float>::Zero(spec.num_costs, spec.capacity);
  rewards_ = RowVector<float>::Zero(spec.capacity);
  terminated_ = RowVector<float>::Zero(spec.capacity);
}

void ReplayBuffer::Add(ConstVectorRef<float> obs, ConstVectorRef<float> action, float reward,
                       ConstVectorRef<float> costs, ConstVectorRef<float> next_obs,
                       bool terminated) {
  obs_.col(next_) = obs;
  actions_.col(next_) = action;
  next_obs_.col(next_) = next_obs;
  costs_.col(next_) = costs;
  rewards_(next_) = reward;
  terminated_(next_) = terminated ? 1.0f : 0.0f;
  next_ = (next_ + 1) % spec_.capacity;
  if (size_ < spec_.capacity) ++size_;
}

void ReplayBuffer::Sample(Rng& rng, ReplayBatch& batch) const {
  TS_CHECK(size_ > 0) << "sampling from an empty replay buffer";
  for (Eigen::Index b = 0; b < batch.obs.cols(); ++b) {
    const auto i = static_cast<Eigen::Index>(rng.UniformInt(static_cast<std::uint64_t>(size_)));
    batch.obs.col(b) = obs_.col(i);
    batch.actions.col(b) = actions_.col(i);
    batch.next_obs.col(b) = next_obs_.col(i);
    batch.costs.col(b) = costs_.col(i);
    batch.rewards(b) = rewards_(i);
    batch.terminated(b) = terminated_(i);
  }
}

void ReplayBuffer::SaveState(StateWriter& w) const {
  w(size_, next_);
  for (int j = 0; j < size_; ++j) {
    for (Eigen::Index i = 0; i < obs_.rows(); ++i) w(obs_(i, j), next_obs_(i, j));
    for (Eigen::Index i = 0; i < actions_.rows(); ++i) w(actions_(i, j));
    for (Eigen::Index i = 0; i < costs_.rows(); ++i) w(costs_(i, j));
    w(rewards_(j), terminated_(j));
  }
}

Status ReplayBuffer::LoadState(StateReader& r) {
  int size = 0, next = 0;
  r(size, next);
  if (!r.status().ok()) return r.status();
  if (size < 0 || size > obs_.cols() || next < 0 || next >= std::max<Eigen::Index>(1, obs_.cols()))
    return DataLoss("replay buffer snapshot of " + std::to_string(size) +
                    " transitions, capacity " + std::to_string(obs_.cols()));
  for (int j = 0; j < size; ++j) {
    for (Eigen::Index i = 0; i < obs_.rows(); ++i) r(obs_(i, j), next_obs_(i, j));
    for (Eigen::Index i = 0; i < actions_.rows(); ++i) r(actions_(i, j));
    for (Eigen::Index i = 0; i < costs_.rows(); ++i) r(costs_(i, j));
    r(rewards_(j), terminated_(j));
  }
  if (!r.status().ok()) return r.status();
  size_ = size;
  next_ = next;
  return Status::Ok();
}

}  // namespace tailsafe::core
