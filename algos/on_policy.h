// The shared machinery of the on-policy learners (ppo.h, ppo_lagrangian.h, cpo.h, dppo_lag.h):
// collection with vectorised envs, GAE for the reward and every cost, episode bookkeeping and the
// constraint estimates over a window of finished episodes, the epoch loop with its logging,
// divergence check, checkpoints and state snapshots, and the PPO minibatch epochs with KL early
// stopping. An algorithm derives from OnPolicyTrainer and overrides the steps it changes (the
// hooks below, in the order an epoch calls them). Each minibatch updates the actor on the calling
// thread and the critics on a second one (they share only read-only data: bit-identical to one
// thread).
//
// Defaults follow CleanRL's ppo_continuous_action.py (2 x 64 tanh, lr 3e-4, 2048 steps per
// epoch, 10 update epochs, gamma 0.99, lambda 0.95, clip 0.2, observation normalisation) and
// OmniSafe's PPO-Lagrangian (target KL 0.02 with early stopping, cost GAE with the same gamma
// and lambda, per-episode cost limit 25). The constraint is on the mean undiscounted episode
// cost of the last finished episodes (J_c per episode, the unit of the cost limit); with several
// cost channels, each has its own estimate against the same limit.
#ifndef TAILSAFE_ALGOS_ON_POLICY_H_
#define TAILSAFE_ALGOS_ON_POLICY_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "algos/adaptive_threshold.h"
#include "algos/algorithm.h"
#include "algos/episode_window.h"
#include "algos/imitation.h"
#include "algos/ppo_update.h"
#include "core/logger.h"
#include "core/normalizer.h"
#include "envs/vector_env.h"
#include "risk/quantile.h"

namespace tailsafe::algos {

struct OnPolicyOptions {
  int num_envs = 4;                        // parallel envs
  int steps_per_env = 512;                 // rollout length per env (4 x 512 = CleanRL's 2048)
  int update_epochs = 10;                  // CleanRL
  int minibatch_size = 64;                 // CleanRL: 2048 / 32
  double gamma = 0.99, gae_lambda = 0.95;  // CleanRL
  double cost_gamma = 0.99, cost_lambda = 0.95;  // OmniSafe (dppo-lag: cost_gamma 1)
  double target_kl = 0.02;    // OmniSafe; stop the epochs when the mean KL exceeds it
  bool normalize_obs = true;  // CleanRL
  // Linear learning-rate annealing (CleanRL's anneal_lr, on by default there): epoch i of n (from
  // 0) steps every Adam optimiser (actor, critics, quantile critics) with lr (1 - i / n). Off by
  // default: measured with zero_cost_free_advantages on cartpole-safe (10 seeds x d = 5, 10, 25),
  // it removed most late collapses at d = 5 but left more seeds over the limit at d = 25 (README,
  // "Tried and not adopted").
  bool anneal_lr = false;
  // Zero cost advantages for a channel with no cost anywhere in the rollout
  // (ZeroCostFreeAdvantages in on_policy.cpp); off by default for the same measurement.
  bool zero_cost_free_advantages = false;
  double cost_limit = 25.0;  // per episode (Safety-Gymnasium's default)
  // Finite-horizon critics (Pardo et al. 2018, "Time Limits in Reinforcement Learning"): every
  // critic's input is the normalised observation followed by the time left tau = (T - t) / T (T
  // the task's time limit, t the steps taken in the episode), and an episode cut by the time
  // limit is terminal for them (V(s, 0) = 0), so their targets no longer bootstrap through the
  // limit. Without it a critic must give one value to states that differ only in the time left,
  // and its lambda-return targets have no fixed point on a task that pays cost until the limit
  // (measured on point-circle: critic mean at s_0 85.8 against an actual episode cost of 3.25).
  // The policy does not see tau (it is a critic input only). An instability cut-off still
  // bootstraps.
  bool critic_time = true;
  // Finished episodes in J_c,k and the mean episode length (algo.episode_window). OmniSafe's
  // 100-episode window spans 5 of its 20-episode epochs; 20 spans about 5 of ours on 500-step
  // tasks.
  int episode_window = 20;
  int num_threads = 2;         // env stepping threads
  ThresholdOptions threshold;  // the limit enforced per epoch (adaptive_threshold.h)
  PpoUpdateOptions update;
  ActorCriticOptions net;
  // Every field once, under its whole key: the field, a one-line doc (provenance above).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("train.num_envs", num_envs, "parallel training envs");
    v("train.threads", num_threads, "env stepping threads (updates use up to 2)");
    v("train.cost_limit", cost_limit, "d, the limit on the mean episode cost (Safety-Gymnasium)");
    v("algo.steps_per_env", steps_per_env, "rollout length per env and epoch (CleanRL: 4 x 512)");
    v("algo.update_epochs", update_epochs, "passes over the rollout per epoch (CleanRL)");
    v("algo.minibatch_size", minibatch_size, "minibatch of the PPO and critic steps (CleanRL)");
    v("algo.gamma", gamma, "reward discount (CleanRL)");
    v("algo.gae_lambda", gae_lambda, "GAE lambda of the reward (CleanRL)");
    v("algo.cost_gamma", cost_gamma, "cost discount (OmniSafe; dppo-lag default 1)");
    v("algo.cost_lambda", cost_lambda, "GAE lambda of the costs (OmniSafe)");
    v("algo.target_kl", target_kl, "stop an epoch's passes when the mean KL exceeds it (OmniSafe)");
    v("algo.critic_time", critic_time,
      "critics see the time left (T - t)/T, time-limit ends terminal (Pardo et al. 2018)");
    v("algo.episode_window", episode_window, "finished episodes in J_c and the episode length");
    v("algo.normalize_obs", normalize_obs, "running mean/std observation normalisation (CleanRL)");
    v("algo.anneal_lr", anneal_lr, "linear learning-rate decay to 0 (CleanRL's anneal_lr)");
    v("algo.zero_cost_free_advantages", zero_cost_free_advantages,
      "zero cost advantages of a channel with no cost in the rollout");
    v("algo.normalize_advantages", update.normalize_advantages,
      "standardise reward advantages per minibatch");
    v("algo.normalize_cost_advantages", update.normalize_advantages_cost,
      "standardise cost advantages (over the rollout, or per minibatch)");
    v("algo.center_cost_advantages", update.center_cost_advantages,
      "centre cost advantages when not standardised (OmniSafe, safety-starter-agents)");
    v("algo.cost_advantages_per_minibatch", update.cost_advantages_per_minibatch,
      "standardise / centre cost advantages per minibatch instead of over the rollout");
    v("algo.clip", update.clip_eps, "surrogate clip range epsilon (Schulman et al. 2017)");
    v("algo.bound_loss_coef", update.bound_loss_coef,
      "weight of the loss on Gaussian means outside [-1.1, 1.1] (rl_games)");
    v("algo.entropy_coef", update.entropy_coef, "entropy bonus weight c2");
    v("algo.max_grad_norm", update.max_grad_norm, "global gradient-norm clip per network");
    v("algo.hidden", net.policy.hidden, "policy hidden layers (CleanRL: 64,64 tanh)");
    v("algo.critic_hidden", net.critic_hidden, "critic hidden layers");
    v("algo.activation", net.policy.activation, "policy hidden activation (CleanRL: tanh)");
    v("algo.critic_activation", net.critic_activation,
      "reward and cost critics' hidden activation");
    v("algo.init", net.policy.init.scheme,
      "weights of policy and critics: orthogonal (CleanRL) or uniform_fan_in (PyTorch, RLtools)");
    v("algo.init_log_std", net.policy.init_log_std, "initial Gaussian log sigma (CleanRL: 0)");
    v("algo.tanh_mean", net.policy.tanh_mean, "Gaussian mean squashed by tanh into the box");
    v("algo.lr", net.actor_adam.lr, "actor Adam step size (CleanRL: 3e-4)");
    v("algo.critic_lr", net.critic_adam.lr, "critic Adam step size");
    v("robust.smooth_coef", update.smooth_coef,
      "SA-PPO smoothness regulariser weight kappa (Zhang et al. 2020; 0: off)");
    v("robust.smooth_epsilon", update.smooth_epsilon,
      "its ball: |delta_j| <= eps in observation units");
    v("robust.smooth_steps", update.smooth_steps, "signed gradient steps of its inner max");
    v("threshold", threshold, "");
  }
  core::Status Validate() const;
};

class OnPolicyTrainer : public Algorithm {
 public:
  // Trains for at least total_steps env steps (whole epochs); one logger row per epoch.
  TrainSummary Train(std::int64_t total_steps, core::Logger* logger,
                     const EpochHook& epoch_end = {}) final;
  // Pretraining (bc.pretrain_steps, at the start of a run that has taken no step: the
  // normaliser first sees the demonstrations' observations) and the regulariser (bc.coef, the
  // PPO learners only).
  core::Status SetDemonstrations(const Demonstrations& demos, const BcOptions& options) override;

  const core::Policy<float>& policy() const { return ac_.policy(); }
  const core::Vector<float>& policy_params() { return ac_.policy_params(); }
  core::ObsNormalizer& normalizer() { return normalizer_; }
  // The deterministic action for one raw observation (normalised with frozen statistics).
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) final;
  // An action sampled from the stochastic policy (the one training constrains), drawing from rng.
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) final;
  // Everything a checkpoint holds: the policy, critics, normaliser and multipliers, then the
  // algorithm's own tensors (AppendTensors).
  std::vector<core::TensorRef> Tensors() final;
  const TrainSummary& summary() const final { return summary_; }
  void SaveState(core::StateWriter& w) final;
  core::Status LoadState(core::StateReader& r) final;
  // The multiplier of cost channel k in the policy loss (0 without multipliers).
  double multiplier(int k) const { return lambdas_(k); }
  // d_t, the limit the multipliers and CPO enforce this epoch (train.cost_limit unless
  // threshold.schedule = adaptive).
  double cost_limit_now() const { return threshold_.value(); }
  std::vector<double> CostAtoms(const core::Vector<float>&) override { return {}; }
  envs::VectorEnv& vector_env() final { return venv_; }
  // The last epoch's rollout with its advantages (what the update saw).
  const core::RolloutBuffer& rollout() const { return rollout_; }
  // Cost channels with a cost critic: the env's, or 0 for a trainer constructed without them.
  int num_costs() const { return ac_.num_costs(); }

 protected:
  // cost_critics = false: no cost critics are fitted or evaluated (ppo, whose loss has no cost
  // term); the costs are still collected, logged and windowed.
  OnPolicyTrainer(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
                  std::uint64_t seed, bool cost_critics = true);

  // What one epoch's update did, for the log row (means over `updates`).
  struct UpdateStats {
    double kl_sum = 0, entropy = 0, value_loss = 0, smoothness = 0, bc_nll = 0;
    int updates = 0;
  };
  // Which atom matrices EvaluateCritics fills (distributional critics): the rollout's columns,
  // the bootstrap values of truncated episodes, or the values after the last step.
  enum class Slot { kRollout, kBootstrap, kLast };

  // The hooks, in the order an epoch calls them. Defaults: PPO's.
  virtual void ScaleLearningRates(double scale) { ac_.ScaleLearningRates(scale); }
  virtual void BeginEpoch() {}
  // Values of obs (num_envs columns) into value_row_ / cost_value_rows_ (default: the scalar
  // critics); col is the first rollout column of the step (kRollout, kBootstrap) or 0 (kLast).
  virtual void EvaluateCritics(const core::Matrix<float>& obs, Slot slot, int col);
  // Env e at rollout column col, before its step's cost enters episode_channel_cost_.
  virtual void OnStep(int /*col*/, int /*env*/) {}
  virtual void OnEpisodeEnd(double /*ret*/, int /*length*/,
                            const core::Vector<double>& /*channel_costs*/) {}
  // After GAE (default: algo.zero_cost_free_advantages).
  virtual void AfterAdvantages();
  // estimate(k): J_c,k, the mean cost of channel k over the episode window (the default).
  virtual void EstimateConstraints(core::Vector<double>& estimate);
  // Called only in epochs in which an episode ended; updates lambdas_ (default: none).
  virtual void UpdateMultipliers(const core::Vector<double>& /*estimate*/) {}
  // The policy and critic update of the epoch (default: PPO minibatch epochs, PpoEpochs).
  virtual UpdateStats Update(const core::Vector<double>& estimate);
  // One PPO minibatch (default: actor with lambdas_ and scalar critics, ppo_update.h).
  virtual PpoStepStats UpdateMinibatch(const int* indices);
  // Whether PpoEpochs may run each pass through PpoActorCritic::UpdatePass (the same numbers as
  // UpdateMinibatch's default, less waiting between threads) instead of calling UpdateMinibatch:
  // only for trainers that do not override UpdateMinibatch (default: false).
  virtual bool PassesThroughUpdatePass() const { return false; }
  // "" while the algorithm's own parameters are finite, else what is not.
  virtual std::string CheckOwnFinite() { return ""; }
  virtual void AppendTensors(std::vector<core::TensorRef>* /*t*/) {}
  // The algorithm's own state after the shared one (SaveState / LoadState).
  virtual void SaveOwnState(core::StateWriter& /*w*/) {}
  virtual void LoadOwnState(core::StateReader& /*r*/) {}

  // update_epochs passes over shuffled minibatches of UpdateMinibatch, stopping after a pass whose
  // mean approximate KL exceeds target_kl.
  UpdateStats PpoEpochs();
  // The smoothness regulariser's radius from the normaliser's current std (robust.smooth_*).
  void SetSmoothRadius();
  // Whether Update takes PPO actor steps (the BC regulariser's place); CPO does not.
  virtual bool ppo_actor_steps() const { return true; }
  void PretrainBc();  // bc.pretrain_steps Adam steps of BC
  // A fresh uniformly random permutation of the rollout's columns into perm_ (Fisher-Yates).
  void Shuffle();
  // c_k = (J_c,k - d_t) / L per channel, L the window's mean true episode length; before any
  // episode has ended, the rollout's mean cost per step minus d_t / time limit (CPO's c, and the
  // qp multipliers').
  core::Vector<double> ConstraintPerStep(const core::Vector<double>& estimate) const;
  // The vector env's output of the step being collected (valid in OnStep).
  const envs::VectorStepOutput& step_output() const { return step_out_; }

  OnPolicyOptions options_;
  core::Rng rng_;
  envs::VectorEnv venv_;
  PpoActorCritic ac_;
  core::ObsNormalizer normalizer_;
  core::RolloutBuffer rollout_;
  core::Vector<float> lambdas_;  // the multipliers in the policy loss, one per cost channel
  const core::Vector<float> no_lambdas_;       // passed instead without cost critics
  std::vector<PpoStepStats> pass_stats_;       // one pass's minibatches (PassesThroughUpdatePass)
  core::Matrix<double> episode_channel_cost_;  // (K x N) running cost per channel
  EpisodeWindow window_;
  AdaptiveThreshold threshold_;
  std::vector<int> perm_;
  core::WorkerPool update_pool_;
  core::RowVector<float> value_row_;
  core::Matrix<float> cost_value_rows_;
  core::Matrix<float> eval_obs_;  // one observation (Act, critics at one state)
  // The critics' input rows past obs_dim (1 with critic_time, else 0) and the time limit T.
  int critic_extra() const { return rollout_.spec().critic_extra; }
  // obs (obs_dim x n, normalised) followed by the time left (T - steps[e]) / T of column e.
  void CriticInput(const core::Matrix<float>& obs, const std::vector<int>& steps,
                   core::Matrix<float>& out) const;
  // CriticInput with the time left tau in every column.
  void CriticInputAt(const core::Matrix<float>& obs, double tau, core::Matrix<float>& out) const;
  core::Matrix<float> eval_critic_obs_;  // (obs_dim + critic_extra x 1) critics at one state

 private:
  // One rollout; false (with summary_.diverged set) if an env rejected a non-finite action.
  bool Collect();
  // summary_.diverged from the parameters and the epoch's losses ("" while all are finite).
  void CheckFinite(double kl, double entropy, double value_loss);
  void ZeroCostFreeAdvantages();
  // The cost advantages standardised (or centred) over the whole rollout, per channel, unless
  // algo.cost_advantages_per_minibatch (ppo_update.h).
  void NormalizeCostAdvantages();
  template <typename Archive>
  void State(Archive& a);  // the shared state but the envs
  // Collection state (preallocated).
  core::Rng sample_rng_, shuffle_rng_;  // actions; minibatch permutations
  int horizon_;                         // T, the task's time limit (0: none)
  core::Matrix<float> raw_obs_, obs_, final_obs_, raw_, actions_, dist_;
  core::Matrix<float> critic_obs_;  // (obs_dim + critic_extra x N) the critics' input
  std::vector<int> final_steps_;    // per env: the length of the episode that just ended
  core::RowVector<float> logp_;
  envs::VectorStepOutput step_out_;
  core::PolicyWorkspace<float> act_ws_;
  core::MlpWorkspace<float> value_ws_;
  std::vector<double> episode_return_, episode_cost_;  // running, per env (cost: all channels)
  std::vector<int> episode_length_;
  std::vector<double> finished_returns_, finished_costs_;  // this epoch's (cost: all channels)
  core::Vector<double> finished_channel_costs_;            // (K) scratch
  TrainSummary summary_;
  core::PolicyWorkspace<float> eval_ws_;  // Act(): batch of one
  core::Matrix<float> eval_action_, eval_raw_;
  core::RowVector<float> eval_logp_;
  // Behaviour cloning (SetDemonstrations).
  BcOptions bc_options_;
  std::unique_ptr<BehaviourCloning> bc_;
  core::Rng bc_rng_{0};
};

// The policy of an on-policy checkpoint for evaluation: the same Gaussian (or categorical)
// policy and observation normaliser as in training, and, given the options of a quantile cost
// critic (dppo-lag) on a one-cost task, that critic (chance-constraint report). One observation
// at a time, no allocation.
class OnPolicyPolicy final : public DeployedPolicy {
 public:
  OnPolicyPolicy(const envs::EnvSpec& spec, const OnPolicyOptions& options,
                 const risk::QuantileCriticOptions* cost_critic = nullptr);
  // The policy's flat parameters, the observation normaliser (and the quantile cost critic).
  std::vector<core::TensorRef> Tensors() override;
  core::Vector<float>& params() { return params_; }
  core::ObsNormalizer& normalizer() { return norm_; }
  const core::Policy<float>& policy() const { return *pi_; }
  const core::Vector<float>& params() const { return params_; }
  const core::ObsNormalizer& normalizer() const { return norm_; }
  bool normalizes_obs() const { return options_.normalize_obs; }
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) override;
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) override;
  std::vector<double> CostAtoms(const core::Vector<float>& obs) override;
  // Gaussian: the mode (tanh'd with squash); categorical: the log-probabilities; both through
  // the frozen observation normaliser.
  int feature_dim() const override { return pi_->discrete() ? pi_->dist_dim() : pi_->action_dim(); }
  bool features_are_log_probs() const override { return pi_->discrete(); }
  void Features(const core::Vector<float>& obs, core::Vector<float>& f) override;
  void FeaturesVjp(const core::Vector<float>& d_f, core::Vector<float>& d_obs) override;

 private:
  void Forward(const core::Vector<float>& obs);  // normalised obs, policy forward pass
  OnPolicyOptions options_;
  std::unique_ptr<core::Policy<float>> pi_;
  core::Vector<float> params_;
  core::ObsNormalizer norm_;
  bool quantile_;  // a quantile cost critic and one cost channel
  risk::QuantileCritic<float> qc_;
  core::Vector<float> qc_params_;
  core::PolicyWorkspace<float> ws_;
  risk::QuantileCriticWorkspace<float> qws_;
  core::Matrix<float> x_, a_, raw_;
  core::Matrix<float> critic_x_;  // the cost critic's input: x_ and the time left 1
  core::RowVector<float> logp_;
  core::Vector<float> feature_obs_, d_x_;  // the observation of the last Features; scratch
};

// The policy network for a task: categorical for discrete actions, else Gaussian.
std::unique_ptr<core::Policy<float>> MakePolicy(const envs::EnvSpec& spec,
                                                const core::PolicyOptions& options);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ON_POLICY_H_
