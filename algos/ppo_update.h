// The PPO / PPO-Lagrangian minibatch update shared by ppo, ppo-lag and ppo-pid.
//
// Math (pure functions, below): the clipped surrogate (Schulman et al. 2017, eq. 7), the
// Lagrangian advantage (A_r - sum_k lambda_k A_c,k) / (1 + sum_k lambda_k) (Ray, Achiam & Amodei
// 2019; the normalisation as in OmniSafe), and squared-error value regression. The update:
// PpoActorCritic owns the policy, a reward critic, one cost critic per cost channel, their Adam
// optimisers and every buffer a minibatch needs, so UpdateMinibatch does not allocate.
#ifndef TAILSAFE_ALGOS_PPO_UPDATE_H_
#define TAILSAFE_ALGOS_PPO_UPDATE_H_

#include <functional>
#include <memory>
#include <vector>

#include "algos/imitation.h"
#include "algos/smoothness.h"
#include "core/optim.h"
#include "core/policy.h"
#include "core/rollout.h"
#include "core/worker_pool.h"

namespace tailsafe::algos {

using core::ConstMatrixRef;
using core::ConstRowVectorRef;
using core::RowVectorRef;

struct SurrogateStats {
  double loss = 0;           // -(1/B) sum_i min(rho_i A_i, clip(rho_i) A_i)
  double approx_kl = 0;      // (1/B) sum_i (rho_i - 1) - log rho_i  (Schulman's "k3" estimator)
  double clip_fraction = 0;  // share of samples whose ratio left [1 - eps, 1 + eps]
};

// Clipped surrogate loss, eq. 7 of Schulman et al. 2017 (negated, to minimise), and its
// gradient with respect to the new log-probabilities: -(1/B) rho_i A_i where the unclipped term
// is the minimum, 0 where the clipped one is.
SurrogateStats ClippedSurrogate(ConstRowVectorRef<float> logp, ConstRowVectorRef<float> logp_old,
                                ConstRowVectorRef<float> adv, float clip_eps,
                                RowVectorRef<float> d_logp);

// out = (A_r - sum_k lambda_k A_c,k) / (1 + sum_k lambda_k).
void LagrangianAdvantage(ConstRowVectorRef<float> adv, ConstMatrixRef<float> cost_adv,
                         const core::Vector<float>& lambdas, RowVectorRef<float> out);

// L = (1/2B) sum_i (v_i - target_i)^2; writes dL/dv = (v - target) / B; returns L.
double ValueLoss(ConstRowVectorRef<float> v, ConstRowVectorRef<float> target,
                 RowVectorRef<float> d_v);

// One regression step of a value network on a batch (obs columns, targets): forward, ValueLoss,
// backward, global-norm clip at max_grad_norm, Adam. grad and d_v are scratch (num_params and
// batch entries). Returns the loss before the step.
double FitValueStep(const core::Mlp<float>& net, core::Vector<float>& params,
                    core::Adam<float>& opt, ConstMatrixRef<float> obs,
                    ConstRowVectorRef<float> target, float max_grad_norm,
                    core::MlpWorkspace<float>& ws, core::Vector<float>& grad,
                    RowVectorRef<float> d_v);

// Defaults follow CleanRL's ppo_continuous_action.py (and Schulman et al. 2017, Table 3).
struct PpoUpdateOptions {
  // Doubles as read (algo.*); the float networks use them as floats.
  double clip_eps = 0.2;       // surrogate clip range epsilon
  double entropy_coef = 0.0;   // c2, entropy bonus weight
  double max_grad_norm = 0.5;  // global-norm clip per network; <= 0 disables
  // Weight of the bound loss on the Gaussian mean outside [-1.1, 1.1] (rl_games'
  // bounds_loss_coef); 0 disables.
  double bound_loss_coef = 0.0;
  bool normalize_advantages = true;  // per minibatch: reward advantages to mean 0, std 1
  // Cost advantages: standardised (mean 0, std 1), so that lambda weighs advantages of the
  // reward's scale; false only centres them (OmniSafe's standardized_cost_adv, which despite its
  // name only subtracts the buffer's mean; Ray, Achiam & Amodei 2019's safety-starter-agents).
  // Over the whole rollout by default (cost_advantages_per_minibatch false, applied by the
  // trainer before the minibatches): per 64-sample minibatch, a batch without a tail sample
  // (CVaR's psi-advantages are zero outside the tail) was blown up to unit variance from critic
  // noise. With algo.zero_cost_free_advantages, a channel with no cost in the whole rollout has
  // its advantages zeroed before this (algos/on_policy.cpp).
  bool normalize_advantages_cost = true;
  bool center_cost_advantages = true;          // used when normalize_advantages_cost is false
  bool cost_advantages_per_minibatch = false;  // the two above per minibatch, not per rollout
  // SA-PPO's smoothness regulariser (algos/smoothness.h): weight kappa (0: off), the ball's
  // radius in observation units, and the inner max's signed steps.
  double smooth_coef = 0.0;
  double smooth_epsilon = 0.0;
  int smooth_steps = 10;
};

struct ActorCriticOptions {
  // CleanRL's 2 x 64 tanh actor, with the Gaussian mean squashed by tanh into the action box
  // (core::PolicyOptions::tanh_mean): unsquashed, the cartpole-safe policies put the mean more
  // than two stds outside the box on most states, where every clipped action is the same and no
  // gradient is left to recover from a collapse (README, cartpole-safe outcomes).
  core::PolicyOptions policy{.tanh_mean = true};
  std::vector<int> critic_hidden = {64, 64};  // reward and cost critics
  // Inputs of the critics beyond the policy's observation (the rollout's critic_obs rows past
  // obs_dim: the time left, OnPolicyOptions::critic_time).
  int critic_extra_inputs = 0;
  core::Activation critic_activation = core::Activation::kTanh;
  core::AdamOptions actor_adam{3e-4, 0.9, 0.999, 1e-5};  // CleanRL: lr 3e-4, eps 1e-5
  core::AdamOptions critic_adam{3e-4, 0.9, 0.999, 1e-5};
  int max_minibatch = 64;
};

struct PpoStepStats {
  SurrogateStats surrogate;
  double value_loss = 0;
  double cost_value_loss = 0;  // summed over cost channels
  double entropy = 0;          // mean over the minibatch
  double actor_grad_norm = 0;  // before clipping
  double smoothness = 0;       // the regulariser's mean KL at the inner max (0 when off)
  double bc_nll = 0;           // the behaviour-cloning minibatch's mean NLL (0 when off)
};

class PpoActorCritic {
 public:
  PpoActorCritic(std::unique_ptr<core::Policy<float>> policy, int num_costs,
                 const ActorCriticOptions& options, core::Rng& rng);

  const core::Policy<float>& policy() const { return *policy_; }
  core::Vector<float>& policy_params() { return policy_params_; }
  core::Adam<float>& actor_optimizer() { return actor_opt_; }
  core::Vector<float>& critic_params() { return critic_params_; }
  core::Vector<float>& cost_critic_params(int k) { return cost_critic_params_[k]; }
  const core::Mlp<float>& critic() const { return critic_; }
  int num_costs() const { return static_cast<int>(cost_critic_params_.size()); }
  // Sets every optimiser's step size to scale times its configured one (learning-rate annealing).
  void ScaleLearningRates(double scale);
  // The smoothness regulariser's radius per network input (obs_dim): eps / std_j of the
  // observation normaliser, or eps without one. Set before the updates that use it.
  void SetSmoothRadius(const core::Vector<float>& radius) { smooth_radius_ = radius; }
  // Behaviour cloning as a regulariser of every actor step: coef times the mean NLL of a
  // demonstration minibatch (algos/imitation.h); nullptr or 0: off.
  void SetBehaviourCloning(BehaviourCloning* bc, float coef) {
    bc_ = bc;
    bc_coef_ = coef;
  }

  // One gradient step of actor and critics on the rollout columns indices[0..batch).
  // With a pool of two or more threads, the actor step and the critics' steps run in parallel
  // (they share only the read-only minibatch, so the numbers do not depend on the pool).
  PpoStepStats UpdateMinibatch(const core::RolloutBuffer& rollout, const int* indices, int batch,
                               const core::Vector<float>& lambdas, const PpoUpdateOptions& options,
                               core::WorkerPool* pool = nullptr);
  // One pass of UpdateMinibatch over `count` minibatches (columns indices[i * batch ..]), with
  // the same numbers; stats[i] is minibatch i's. Within a pass the advantages and targets are
  // fixed, so the actor's steps and each critic's steps are independent sequences: with a pool
  // of two or more threads, one thread takes the actor's steps, another the cost critics', and
  // the reward critic's steps are split between them so that the two finish together by the
  // step times of the previous pass (measured; the first pass assumes equal ones). Per-minibatch
  // hand-offs (UpdateMinibatch) left the thread with two critics the bottleneck of every step.
  void UpdatePass(const core::RolloutBuffer& rollout, const int* indices, int count, int batch,
                  const core::Vector<float>& lambdas, const PpoUpdateOptions& options,
                  core::WorkerPool* pool, PpoStepStats* stats);
  // The critics' regression steps on `count` minibatches (columns indices[i * batch ..]) beside
  // head, other work that touches no critic (CPO's policy step), scheduled as UpdatePass
  // schedules the actor's steps; the same numbers as the minibatches' steps one by one, in
  // order. head_seconds carries head's time from call to call (0: unknown); value_losses[i] is
  // the reward critic's loss on minibatch i.
  void FitCriticsAlongside(const core::RolloutBuffer& rollout, const int* indices, int count,
                           int batch, const PpoUpdateOptions& options, core::WorkerPool* pool,
                           const std::function<void()>& head, double& head_seconds,
                           double* value_losses);
  // Only the actor's step on those columns (dppo-lag fits its own quantile critics).
  PpoStepStats ActorMinibatch(const core::RolloutBuffer& rollout, const int* indices, int batch,
                              const core::Vector<float>& lambdas, const PpoUpdateOptions& options);

  // The mutable state (parameters and optimiser moments), for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(policy_params_, critic_params_, cost_critic_params_, actor_opt_, critic_opt_,
      cost_critic_opts_, smooth_rng_);
  }

 private:
  std::unique_ptr<core::Policy<float>> policy_;
  core::Mlp<float> critic_;  // shared architecture of reward and cost critics
  ActorCriticOptions options_;
  core::Vector<float> policy_params_, policy_grad_;
  core::Vector<float> critic_params_;
  std::vector<core::Vector<float>> cost_critic_params_;
  core::Adam<float> actor_opt_, critic_opt_;
  std::vector<core::Adam<float>> cost_critic_opts_;
  void Gather(const core::RolloutBuffer& rollout, const int* indices, int batch);
  void PrepareAdvantages(int batch, const core::Vector<float>& lambdas,
                         const PpoUpdateOptions& options);
  void ActorStep(int batch, const PpoUpdateOptions& options, PpoStepStats* stats);
  // Every critic's step on the columns indices[0..batch) (CriticLaneStep, in lane order);
  // returns the reward critic's loss and sets *cost_loss to the cost critics' sum.
  double FitCritics(const core::RolloutBuffer& rollout, const int* indices, int batch,
                    const PpoUpdateOptions& options, double* cost_loss);
  core::PolicyWorkspace<float> policy_ws_;
  SmoothnessRegularizer smooth_;
  core::Vector<float> smooth_radius_;
  core::Rng smooth_rng_;  // the inner max's uniform starts
  BehaviourCloning* bc_ = nullptr;
  float bc_coef_ = 0;
  // Gathered minibatch (dim x max_minibatch) and per-sample scratch.
  core::Matrix<float> mb_obs_, mb_raw_, mb_cost_adv_, d_mean_;
  core::RowVector<float> mb_logp_old_, mb_adv_, logp_, d_logp_, entropy_;
  // Each critic's own minibatch buffers (0: reward, 1 + k: cost critic k), so that the critics
  // can step on other threads than the actor and each other, and the last pass's seconds per
  // step (UpdatePass).
  struct CriticLane {
    core::Matrix<float> obs;
    core::RowVector<float> target, d_v;
    core::MlpWorkspace<float> ws;
    core::Vector<float> grad;
    double step_seconds = 0;
  };
  std::vector<CriticLane> lanes_;
  double actor_pass_seconds_ = 0;          // UpdatePass's actor steps, last pass
  std::vector<double> pass_value_losses_;  // minibatch i's reward critic loss
  std::vector<double> pass_cost_losses_;   // minibatch i, cost critic k at i * num_costs() + k
  // Thread 0 runs head() and then the reward critic's last steps, thread 1 the reward critic's
  // first steps and then the cost critics' (UpdatePass); on one thread, head then the critics.
  template <typename Head>
  void ScheduleCritics(const core::RolloutBuffer& rollout, const int* indices, int count, int batch,
                       const PpoUpdateOptions& options, core::WorkerPool* pool, Head&& head,
                       double& head_seconds);
  // Critic `lane`'s regression step on the columns indices[0..batch); returns its loss.
  double CriticLaneStep(int lane, const core::RolloutBuffer& rollout, const int* indices, int batch,
                        const PpoUpdateOptions& options);
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_PPO_UPDATE_H_
