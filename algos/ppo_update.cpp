#include "algos/ppo_update.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;
using core::Vector;

SurrogateStats ClippedSurrogate(ConstRowVectorRef<float> logp, ConstRowVectorRef<float> logp_old,
                                ConstRowVectorRef<float> adv, float clip_eps,
                                RowVectorRef<float> d_logp) {
  const Eigen::Index batch = logp.size();
  SurrogateStats stats;
  double loss = 0, kl = 0;
  int clipped = 0;
  for (Eigen::Index i = 0; i < batch; ++i) {
    const float log_ratio = logp(i) - logp_old(i);
    const float rho = std::exp(log_ratio);
    const float rho_clipped = std::clamp(rho, 1.0f - clip_eps, 1.0f + clip_eps);
    const float unclipped = rho * adv(i), clipped_term = rho_clipped * adv(i);
    // d/dlogp of rho A is rho A; the clipped term is constant outside the clip range.
    const bool use_unclipped = unclipped <= clipped_term;
    loss -= std::min(unclipped, clipped_term);
    d_logp(i) = use_unclipped ? -unclipped / static_cast<float>(batch) : 0.0f;
    kl += (rho - 1.0f) - log_ratio;
    clipped += std::abs(rho - 1.0f) > clip_eps;
  }
  stats.loss = loss / static_cast<double>(batch);
  stats.approx_kl = kl / static_cast<double>(batch);
  stats.clip_fraction = static_cast<double>(clipped) / static_cast<double>(batch);
  return stats;
}

void LagrangianAdvantage(ConstRowVectorRef<float> adv, ConstMatrixRef<float> cost_adv,
                         const Vector<float>& lambdas, RowVectorRef<float> out) {
  TS_CHECK_EQ(lambdas.size(), cost_adv.rows());
  out = adv;
  for (Eigen::Index k = 0; k < lambdas.size(); ++k) out -= lambdas(k) * cost_adv.row(k);
  out /= 1.0f + lambdas.sum();
}

double ValueLoss(ConstRowVectorRef<float> v, ConstRowVectorRef<float> target,
                 RowVectorRef<float> d_v) {
  const float inv_b = 1.0f / static_cast<float>(v.size());
  d_v = (v - target) * inv_b;
  return 0.5 * (v - target).cast<double>().squaredNorm() / static_cast<double>(v.size());
}

double FitValueStep(const core::Mlp<float>& net, Vector<float>& params, core::Adam<float>& opt,
                    ConstMatrixRef<float> obs, ConstRowVectorRef<float> target, float max_grad_norm,
                    core::MlpWorkspace<float>& ws, Vector<float>& grad, RowVectorRef<float> d_v) {
  net.Forward(params.data(), obs, ws);
  const double loss = ValueLoss(ws.output(), target, d_v);
  net.Backward(params.data(), d_v, ws, grad.data());
  core::ClipGradNorm<float>(grad, max_grad_norm);
  opt.Step(params, grad);
  return loss;
}

PpoActorCritic::PpoActorCritic(std::unique_ptr<core::Policy<float>> policy, int num_costs,
                               const ActorCriticOptions& options, core::Rng& rng)
    : policy_(std::move(policy)),
      critic_(core::MlpSpec{policy_->obs_dim() + options.critic_extra_inputs, options.critic_hidden,
                            1, options.critic_activation, core::Activation::kIdentity}),
      options_(options),
      policy_params_(Vector<float>::Zero(policy_->num_params())),
      policy_grad_(Vector<float>::Zero(policy_->num_params())),
      critic_params_(Vector<float>::Zero(critic_.num_params())),
      actor_opt_(policy_->num_params(), options.actor_adam),
      critic_opt_(critic_.num_params(), options.critic_adam),
      policy_ws_(policy_->MakeWorkspace(options.max_minibatch)),
      smooth_(*policy_, options.max_minibatch),
      smooth_radius_(Vector<float>::Zero(policy_->obs_dim())),
      smooth_rng_(rng.Split("smoothness")) {
  // Separate streams, so adding a cost critic does not change the policy's initial weights.
  core::Rng policy_rng = rng.Split("policy_init");
  core::Rng critic_rng = rng.Split("critic_init");
  policy_->Init(policy_params_, policy_rng);
  // Value heads: orthogonal, hidden gain sqrt(2), output gain 1 (CleanRL), or as the policy's
  // scheme says (uniform_fan_in has no gains).
  const core::InitOptions critic_init{options.policy.init.scheme, 1.4142135623730951, 1.0};
  critic_.Init(critic_params_, critic_rng, critic_init);
  for (int k = 0; k < num_costs; ++k) {
    core::Rng cost_rng = rng.Split("cost_critic_init").Split(static_cast<std::uint64_t>(k));
    cost_critic_params_.emplace_back(Vector<float>::Zero(critic_.num_params()));
    critic_.Init(cost_critic_params_.back(), cost_rng, critic_init);
    cost_critic_opts_.emplace_back(critic_.num_params(), options.critic_adam);
  }
  const int b = options.max_minibatch;
  mb_obs_ = Matrix<float>::Zero(policy_->obs_dim(), b);
  mb_raw_ = Matrix<float>::Zero(policy_->action_dim(), b);
  d_mean_ = Matrix<float>::Zero(policy_->net().output_dim(), b);
  mb_cost_adv_ = Matrix<float>::Zero(num_costs, b);
  for (RowVector<float>* v : {&mb_logp_old_, &mb_adv_, &logp_, &d_logp_, &entropy_})
    *v = RowVector<float>::Zero(b);
  for (int c = 0; c <= num_costs; ++c)
    lanes_.push_back({Matrix<float>::Zero(critic_.input_dim(), b), RowVector<float>::Zero(b),
                      RowVector<float>::Zero(b), critic_.MakeWorkspace(b),
                      Vector<float>::Zero(critic_.num_params()), 0.0});
}

void PpoActorCritic::Gather(const core::RolloutBuffer& rollout, const int* indices, int batch) {
  TS_CHECK_LE(batch, options_.max_minibatch);
  for (int b = 0; b < batch; ++b) {
    const int i = indices[b];
    mb_obs_.col(b) = rollout.obs.col(i);
    mb_raw_.col(b) = rollout.raw_actions.col(i);
    mb_logp_old_(b) = rollout.logp(i);
    mb_adv_(b) = rollout.advantages(i);
    // The rollout's first num_costs() channels (all of them, or none without cost critics).
    mb_cost_adv_.col(b) = rollout.cost_advantages.col(i).head(num_costs());
  }
}

double PpoActorCritic::FitCritics(const core::RolloutBuffer& rollout, const int* indices, int batch,
                                  const PpoUpdateOptions& options, double* cost_loss) {
  // Regression on the lambda-returns: the reward critic, then each cost critic.
  const double value_loss = CriticLaneStep(0, rollout, indices, batch, options);
  *cost_loss = 0;
  for (int k = 0; k < num_costs(); ++k)
    *cost_loss += CriticLaneStep(1 + k, rollout, indices, batch, options);
  return value_loss;
}

PpoStepStats PpoActorCritic::UpdateMinibatch(const core::RolloutBuffer& rollout, const int* indices,
                                             int batch, const Vector<float>& lambdas,
                                             const PpoUpdateOptions& options,
                                             core::WorkerPool* pool) {
  TS_CHECK_EQ(lambdas.size(), num_costs());
  Gather(rollout, indices, batch);
  PrepareAdvantages(batch, lambdas, options);
  PpoStepStats stats;
  auto job = [&](int t) {
    if (t == 0) ActorStep(batch, options, &stats);
    if (t == 1 || !pool || pool->size() < 2)
      stats.value_loss = FitCritics(rollout, indices, batch, options, &stats.cost_value_loss);
  };
  if (pool && pool->size() >= 2)
    pool->Run(job);
  else
    job(0);
  return stats;
}

double PpoActorCritic::CriticLaneStep(int lane, const core::RolloutBuffer& rollout,
                                      const int* indices, int batch,
                                      const PpoUpdateOptions& options) {
  CriticLane& l = lanes_[lane];
  for (int b = 0; b < batch; ++b) {
    const int i = indices[b];
    l.obs.col(b) = rollout.critic_obs.col(i);
    l.target(b) = lane == 0 ? rollout.returns(i) : rollout.cost_returns(lane - 1, i);
  }
  Vector<float>& params = lane == 0 ? critic_params_ : cost_critic_params_[lane - 1];
  core::Adam<float>& opt = lane == 0 ? critic_opt_ : cost_critic_opts_[lane - 1];
  return FitValueStep(critic_, params, opt, l.obs.leftCols(batch), l.target.head(batch),
                      static_cast<float>(options.max_grad_norm), l.ws, l.grad, l.d_v.head(batch));
}

template <typename Head>
void PpoActorCritic::ScheduleCritics(const core::RolloutBuffer& rollout, const int* indices,
                                     int count, int batch, const PpoUpdateOptions& options,
                                     core::WorkerPool* pool, Head&& head, double& head_seconds) {
  TS_CHECK_LE(batch, options_.max_minibatch);
  using Clock = std::chrono::steady_clock;
  const int k_count = num_costs();
  pass_value_losses_.assign(count, 0.0);
  pass_cost_losses_.assign(static_cast<std::size_t>(count) * k_count, 0.0);
  // Critic `lane`'s steps [begin, end); returns their seconds.
  const auto run = [&](int lane, int begin, int end) {
    const auto start = Clock::now();
    for (int i = begin; i < end; ++i) {
      const int* columns = indices + static_cast<std::ptrdiff_t>(i) * batch;
      const double loss = CriticLaneStep(lane, rollout, columns, batch, options);
      if (lane == 0)
        pass_value_losses_[i] = loss;
      else
        pass_cost_losses_[static_cast<std::size_t>(i) * k_count + lane - 1] = loss;
    }
    return std::chrono::duration<double>(Clock::now() - start).count();
  };
  const auto timed_head = [&] {
    const auto start = Clock::now();
    head();
    head_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  };
  if (pool == nullptr || pool->size() < 2) {
    timed_head();
    for (int lane = 0; lane <= k_count; ++lane)
      lanes_[lane].step_seconds = run(lane, 0, count) / count;
    return;
  }
  // Thread 0: the head, then the reward critic's steps [split, count); thread 1: the reward
  // critic's [0, split), then the cost critics'. With the head's last time h and per-step times
  // r and c (all cost critics), the loads h + r (count - split) and r split + c count are equal
  // at split = (h + (r - c) count) / 2r; unknown times count as 1 s a step.
  const auto known = [](double seconds) { return seconds > 0 ? seconds : 1.0; };
  const double h = head_seconds > 0 ? head_seconds : count, r = known(lanes_[0].step_seconds);
  double c = 0;
  for (int lane = 1; lane <= k_count; ++lane) c += known(lanes_[lane].step_seconds);
  const int split =
      std::clamp(static_cast<int>(std::lround((h + (r - c) * count) / (2.0 * r))), 0, count);
  std::atomic<bool> reward_head_done{false};
  double reward_tail_seconds = 0, reward_head_seconds = 0;
  auto job = [&](int t) {
    if (t == 0) {
      timed_head();
      // The reward critic's state after step split - 1, written by thread 1.
      while (!reward_head_done.load(std::memory_order_acquire)) __builtin_ia32_pause();
      reward_tail_seconds = run(0, split, count);
    } else if (t == 1) {
      reward_head_seconds = run(0, 0, split);
      reward_head_done.store(true, std::memory_order_release);
      for (int lane = 1; lane <= k_count; ++lane)
        lanes_[lane].step_seconds = run(lane, 0, count) / count;
    }
  };
  pool->Run(job);
  lanes_[0].step_seconds = (reward_head_seconds + reward_tail_seconds) / count;
}

void PpoActorCritic::UpdatePass(const core::RolloutBuffer& rollout, const int* indices, int count,
                                int batch, const Vector<float>& lambdas,
                                const PpoUpdateOptions& options, core::WorkerPool* pool,
                                PpoStepStats* stats) {
  TS_CHECK_EQ(lambdas.size(), num_costs());
  TS_CHECK(count > 0);
  for (int i = 0; i < count; ++i) stats[i] = PpoStepStats{};
  // The head: the actor's steps, one sequence.
  const auto actor = [&] {
    for (int i = 0; i < count; ++i) {
      Gather(rollout, indices + static_cast<std::ptrdiff_t>(i) * batch, batch);
      PrepareAdvantages(batch, lambdas, options);
      ActorStep(batch, options, &stats[i]);
    }
  };
  ScheduleCritics(rollout, indices, count, batch, options, pool, actor, actor_pass_seconds_);
  // The cost value losses summed over the critics in order, as FitCritics does.
  const int k_count = num_costs();
  for (int i = 0; i < count; ++i) {
    stats[i].value_loss = pass_value_losses_[i];
    double sum = 0;
    for (int k = 0; k < k_count; ++k)
      sum += pass_cost_losses_[static_cast<std::size_t>(i) * k_count + k];
    stats[i].cost_value_loss = sum;
  }
}

void PpoActorCritic::FitCriticsAlongside(const core::RolloutBuffer& rollout, const int* indices,
                                         int count, int batch, const PpoUpdateOptions& options,
                                         core::WorkerPool* pool, const std::function<void()>& head,
                                         double& head_seconds, double* value_losses) {
  TS_CHECK(count > 0);
  ScheduleCritics(rollout, indices, count, batch, options, pool, head, head_seconds);
  for (int i = 0; i < count; ++i) value_losses[i] = pass_value_losses_[i];
}

void PpoActorCritic::ScaleLearningRates(double scale) {
  actor_opt_.options().lr = scale * options_.actor_adam.lr;
  critic_opt_.options().lr = scale * options_.critic_adam.lr;
  for (core::Adam<float>& o : cost_critic_opts_) o.options().lr = scale * options_.critic_adam.lr;
}

void PpoActorCritic::PrepareAdvantages(int batch, const Vector<float>& lambdas,
                                       const PpoUpdateOptions& options) {
  auto adv = mb_adv_.head(batch);
  auto cost_adv = mb_cost_adv_.leftCols(batch);
  if (options.normalize_advantages) core::NormalizeAdvantages(adv, false);
  if (options.cost_advantages_per_minibatch &&
      (options.normalize_advantages_cost || options.center_cost_advantages))
    for (int k = 0; k < num_costs(); ++k)
      core::NormalizeAdvantages(cost_adv.row(k), !options.normalize_advantages_cost);
  // The Lagrangian advantage replaces the reward advantage in the surrogate.
  if (num_costs() > 0) LagrangianAdvantage(adv, cost_adv, lambdas, adv);
}

PpoStepStats PpoActorCritic::ActorMinibatch(const core::RolloutBuffer& rollout, const int* indices,
                                            int batch, const Vector<float>& lambdas,
                                            const PpoUpdateOptions& options) {
  TS_CHECK_EQ(lambdas.size(), num_costs());
  Gather(rollout, indices, batch);
  PrepareAdvantages(batch, lambdas, options);
  PpoStepStats stats;
  ActorStep(batch, options, &stats);
  return stats;
}

// Actor: clipped surrogate minus the entropy bonus, on the gathered minibatch whose mb_adv_
// already holds the (Lagrangian) advantages.
void PpoActorCritic::ActorStep(int batch, const PpoUpdateOptions& options, PpoStepStats* stats) {
  const auto obs = mb_obs_.leftCols(batch);
  const core::Policy<float>& pi = *policy_;
  pi.Forward(policy_params_.data(), obs, policy_ws_);
  pi.LogProb(policy_params_.data(), policy_ws_, mb_raw_.leftCols(batch), logp_.head(batch));
  pi.Entropy(policy_params_.data(), policy_ws_, entropy_.head(batch));
  stats->surrogate = ClippedSurrogate(logp_.head(batch), mb_logp_old_.head(batch),
                                      mb_adv_.head(batch), options.clip_eps, d_logp_.head(batch));
  stats->entropy = entropy_.head(batch).mean();
  pi.BackwardLogProb(
      policy_params_.data(), policy_ws_, mb_raw_.leftCols(batch), d_logp_.head(batch),
      -static_cast<float>(options.entropy_coef) / static_cast<float>(batch), policy_grad_.data());
  if (options.bound_loss_coef > 0 && !pi.discrete()) {
    // Bound loss (rl_games, Makoviichuk & Makoviychuk): coef * mean_i sum_j
    // [max(mu_ij - b, 0)^2 + min(mu_ij + b, 0)^2] with b = 1.1, keeping the Gaussian mean near the
    // action box [-1, 1] where clipped samples still differ. Minimised, so its gradient adds to
    // the one of the negated surrogate that BackwardLogProb wrote.
    constexpr float kBound = 1.1f;
    const auto mu = policy_ws_.net.output().leftCols(batch);
    const float scale =
        2.0f * static_cast<float>(options.bound_loss_coef) / static_cast<float>(batch);
    d_mean_.leftCols(batch) =
        scale * ((mu.array() - kBound).max(0.0f) + (mu.array() + kBound).min(0.0f)).matrix();
    pi.net().Backward(policy_params_.data(), d_mean_.leftCols(batch), policy_ws_.net,
                      policy_grad_.data(), /*accumulate=*/true);
  }
  if (bc_ && bc_coef_ > 0)
    stats->bc_nll = bc_->AddGradient(policy_params_.data(), bc_coef_, policy_grad_.data());
  if (options.smooth_coef > 0)
    stats->smoothness = smooth_.AddGradient(policy_params_.data(), obs, smooth_radius_,
                                            static_cast<float>(options.smooth_coef),
                                            options.smooth_steps, smooth_rng_, policy_grad_.data());
  stats->actor_grad_norm = core::ClipGradNorm<float>(policy_grad_, options.max_grad_norm);
  actor_opt_.Step(policy_params_, policy_grad_);
}

}  // namespace tailsafe::algos
