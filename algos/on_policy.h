// On-policy training for ppo, ppo-lag, ppo-pid, cpo and dppo-lag: collection with vectorised
// envs, GAE for the reward and every cost, minibatch epochs of the PPO(-Lagrangian) update with KL
// early stopping (cpo: its trust-region step), and the multiplier update once per epoch. dppo-lag
// swaps the scalar critics for quantile critics and the advantages for risk advantages
// (algos/distributional.h). Each minibatch updates the actor on the calling thread and the
// critics on a second one (they share only read-only data: bit-identical to one thread).
//
// Defaults follow CleanRL's ppo_continuous_action.py (2 x 64 tanh, lr 3e-4, 2048 steps per
// epoch, 10 update epochs, gamma 0.99, lambda 0.95, clip 0.2, observation normalisation) and
// OmniSafe's PPO-Lagrangian (target KL 0.02 with early stopping, cost GAE with the same gamma
// and lambda, per-episode cost limit 25). The constraint is on the mean undiscounted episode
// cost of the episodes that ended in the epoch (J_c per episode, the unit of the cost limit);
// with several cost channels, each has its own multiplier against the same limit.
#ifndef TAILSAFE_ALGOS_ON_POLICY_H_
#define TAILSAFE_ALGOS_ON_POLICY_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "algos/algorithm.h"
#include "algos/cpo.h"
#include "algos/distributional.h"
#include "algos/dual_update.h"
#include "algos/episode_window.h"
#include "algos/ppo_update.h"
#include "core/logger.h"
#include "core/normalizer.h"
#include "envs/vector_env.h"

namespace tailsafe::algos {

enum class MultiplierKind { kNone, kLagrange, kPid };
enum class PolicyUpdate { kPpo, kCpo };

struct OnPolicyOptions {
  MultiplierKind multiplier = MultiplierKind::kLagrange;
  PolicyUpdate policy_update = PolicyUpdate::kPpo;  // cpo: the trust-region step of cpo.h
  bool distributional = false;  // dppo-lag: quantile critics and risk advantages (distributional.h)
  int num_envs = 4;             // parallel envs
  int steps_per_env = 512;      // rollout length per env (4 x 512 = CleanRL's 2048)
  int update_epochs = 10;       // CleanRL
  int minibatch_size = 64;      // CleanRL: 2048 / 32
  float gamma = 0.99f, gae_lambda = 0.95f;        // CleanRL
  float cost_gamma = 0.99f, cost_lambda = 0.95f;  // OmniSafe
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
  // Finished episodes in J_c,k and the mean episode length (algo.episode_window). OmniSafe's
  // 100-episode window spans 5 of its 20-episode epochs; 20 spans about 5 of ours on 500-step
  // tasks.
  int episode_window = 20;
  int num_threads = 2;  // env stepping threads
  PpoUpdateOptions update;
  ActorCriticOptions net;
  // The multiplier update of each constraint (lagrange.method; ppo-pid: always pid). Default:
  // the augmented Lagrangian (mu = 0.1, APPO), chosen by measurement: its last iterate settles
  // on chain-cmdp's LP optimum where Adam ascent swings between always-run and always-walk, and on
  // cartpole-safe at d = 10 it met the limit on 5 of 5 seeds against 4 of 5 (README, "Dual
  // updates").
  DualOptions dual = [] {
    DualOptions d;
    d.method = DualMethod::kAugmented;
    return d;
  }();
  CpoOptions cpo;
  DistributionalOptions dist;
  core::Status Validate() const;
};

class OnPolicyTrainer final : public Algorithm {
 public:
  OnPolicyTrainer(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
                  std::uint64_t seed);

  // Trains for at least total_steps env steps (whole epochs); one logger row per epoch.
  TrainSummary Train(std::int64_t total_steps, core::Logger* logger,
                     const EpochHook& epoch_end = {}) override;

  const core::Policy<float>& policy() const { return ac_.policy(); }
  const core::Vector<float>& policy_params() { return ac_.policy_params(); }
  core::ObsNormalizer& normalizer() { return normalizer_; }
  // The deterministic action for one raw observation (normalised with frozen statistics).
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) override;
  // An action sampled from the stochastic policy (the one training constrains), drawing from rng.
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) override;
  // Everything a checkpoint holds.
  std::vector<core::TensorRef> Tensors() override;
  const TrainSummary& summary() const override { return summary_; }
  void SaveState(core::StateWriter& w) override;
  core::Status LoadState(core::StateReader& r) override;
  double multiplier(int k) const;
  // dppo-lag: the sorted atoms of a quantile critic (channel 0: reward, 1 + k: cost k) at one
  // raw observation; empty for the other algorithms.
  std::vector<double> CriticAtoms(const core::Vector<float>& obs, int channel);
  // The cost critic's atoms for the chance-constraint report: empty unless dppo-lag on a task
  // with one cost channel (an episode cost summed over channels is not given by per-channel
  // quantiles).
  std::vector<double> CostAtoms(const core::Vector<float>& obs) override {
    return num_costs() == 1 ? CriticAtoms(obs, 1) : std::vector<double>{};
  }
  // The training envs (e.g. to put a shield between the policy and them).
  envs::VectorEnv& vector_env() override { return venv_; }
  int num_costs() const { return ac_.num_costs(); }

 private:
  // One rollout; false (with summary_.diverged set) if an env rejected a non-finite action.
  bool Collect();
  // summary_.diverged from the parameters and the epoch's losses ("" while all are finite).
  void CheckFinite(double kl, double entropy, double value_loss);
  // Values of obs (num_envs columns) into value_row_ / cost_value_rows_: the scalar critics, or
  // the means of the quantile critics whose atoms also go to column col of the atom matrices
  // (at, one per channel: reward first).
  void EvaluateCritics(const core::Matrix<float>& obs, std::vector<core::Matrix<float>>* at,
                       int col);
  void QuantileTargets();
  void ApplyRiskAdvantages();
  void ZeroCostFreeAdvantages();
  void Shuffle(core::Rng& rng);
  template <typename Archive>
  void State(Archive& a);  // everything but the envs
  OnPolicyOptions options_;
  core::Rng rng_;
  envs::VectorEnv venv_;
  PpoActorCritic ac_;
  core::ObsNormalizer normalizer_;
  core::RolloutBuffer rollout_;
  std::vector<DualUpdate> duals_;  // one per cost channel
  core::Vector<float> lambdas_;
  // Collection state (preallocated).
  core::Rng sample_rng_, shuffle_rng_;  // actions; minibatch permutations
  core::Matrix<float> raw_obs_, obs_, final_obs_, raw_, actions_, dist_;
  core::RowVector<float> logp_;
  envs::VectorStepOutput step_out_;
  core::PolicyWorkspace<float> act_ws_;
  core::MlpWorkspace<float> value_ws_;
  std::vector<double> episode_return_, episode_cost_;  // running, per env (cost: all channels)
  std::vector<int> episode_length_;
  core::Matrix<double> episode_channel_cost_;              // (K x N) running cost per channel
  std::vector<double> finished_returns_, finished_costs_;  // this epoch's (cost: all channels)
  EpisodeWindow window_;
  core::Vector<double> finished_channel_costs_;  // (K) scratch
  std::vector<int> perm_;
  TrainSummary summary_;
  std::unique_ptr<CpoUpdater> cpo_;
  core::WorkerPool update_pool_;
  core::RowVector<float> value_row_;
  core::Matrix<float> cost_value_rows_;
  // dppo-lag: quantile critics, risk measures and atoms (index 0: reward, 1 + k: cost k).
  std::unique_ptr<QuantileCriticSet> qcritics_;
  std::unique_ptr<risk::RiskMeasure> objective_, constraint_;
  std::unique_ptr<RiskAdvantage> objective_adv_, constraint_adv_;
  core::RowVector<float> adv_row_;
  std::vector<core::Matrix<float>> atoms_, boot_atoms_, last_atoms_, targets_;
  risk::QuantileCriticWorkspace<float> q_ws_;
  core::RowVector<float> channel_row_, prefix_row_;
  EpisodeWindow risk_window_;  // the last risk.window episodes (or this epoch's, if more)
  // Episode-reference cost advantages: cost accrued before each step (K x T*N), the sorted
  // window and psi for its size.
  core::Matrix<float> cost_prefix_;
  std::vector<float> sorted_window_;
  std::unique_ptr<RiskAdvantage> episode_adv_;
  core::PolicyWorkspace<float> eval_ws_;  // Act(): batch of one
  core::Matrix<float> eval_obs_, eval_action_, eval_raw_;
  core::RowVector<float> eval_logp_;
};

// The policy of an on-policy checkpoint for evaluation: the same Gaussian (or categorical)
// policy and observation normaliser as in training, and for dppo-lag on a one-cost task the
// quantile cost critic (chance-constraint report). One observation at a time, no allocation.
class OnPolicyPolicy final : public DeployedPolicy {
 public:
  OnPolicyPolicy(const envs::EnvSpec& spec, const OnPolicyOptions& options);
  core::Status Load(const std::string& path) override;
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) override;
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) override;
  std::vector<double> CostAtoms(const core::Vector<float>& obs) override;

 private:
  void Forward(const core::Vector<float>& obs);  // normalised obs, policy forward pass
  OnPolicyOptions options_;
  std::unique_ptr<core::Policy<float>> pi_;
  core::Vector<float> params_;
  core::ObsNormalizer norm_;
  bool quantile_;  // dppo-lag with one cost channel
  risk::QuantileCritic<float> qc_;
  core::Vector<float> qc_params_;
  core::PolicyWorkspace<float> ws_;
  risk::QuantileCriticWorkspace<float> qws_;
  core::Matrix<float> x_, a_, raw_;
  core::RowVector<float> logp_;
};

// The policy network for a task: categorical for discrete actions, else Gaussian.
std::unique_ptr<core::Policy<float>> MakePolicy(const envs::EnvSpec& spec,
                                                const core::PolicyOptions& options);

// Sets the multiplier and policy update of "ppo", "ppo-lag", "ppo-pid" or "cpo".
core::Status ConfigureOnPolicyAlgo(const std::string& name, OnPolicyOptions* options);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ON_POLICY_H_
