// Off-policy training for sac-lag and wcsac: collection with vectorised envs into a uniform
// replay buffer, gradient steps of the SAC-Lagrangian agent (algos/sac.h, where the equations,
// the d_step conversion, the CVaR constraint and the TQC truncation are written down), and one
// logger row per epoch of algo.steps_per_epoch env steps.
//
// Collection: until algo.learning_starts env steps, actions are uniform on the action box
// (CleanRL); afterwards a = tanh(mu + sigma eps) from the current actor. The actor works on
// [-1, 1]^act_dim, rescaled affinely to the task's bounds for the env; the replay buffer stores
// the [-1, 1] action the critics see, and the observations as the critics see them (followed by
// the time left, algo.critic_time). A truncated step stores the final observation as s'; an
// instability cut-off bootstraps from it, and the time limit is terminal once the critics see
// the time (without algo.critic_time it bootstraps too). After every vector
// step of N envs (N transitions), N * algo.updates_per_step gradient steps follow once the
// buffer holds learning_starts transitions: the update-to-data ratio is updates_per_step.
//
// Defaults: buffer 1e6 and batch 256 (SAC / CleanRL); learning_starts 1000 (CleanRL: 5000; our
// tasks have short horizons, 2 point-circle or 5 pendulum episodes of random data suffice to
// start); one env on one thread (env steps take microseconds against milliseconds per update,
// so more envs only change the data mix); no observation normalisation (as in SAC / CleanRL).
// The constraint is per cost channel, on the episode cost: after each epoch in which an episode
// ended, each multiplier takes one update with the mean (sac-lag) or upper-tail CVaR_alpha
// (wcsac) of the channel's last finished episode costs against the per-episode train.cost_limit
// d (sac.h; algo.step_dual: the former per-step rule against d_step).
#ifndef TAILSAFE_ALGOS_OFF_POLICY_H_
#define TAILSAFE_ALGOS_OFF_POLICY_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "algos/algorithm.h"
#include "algos/episode_window.h"
#include "algos/sac.h"
#include "core/checkpoint.h"
#include "core/logger.h"
#include "envs/vector_env.h"
#include "risk/risk_measure.h"

namespace tailsafe::algos {

struct OffPolicyOptions {
  int num_envs = 1;            // train.num_envs
  int num_threads = 1;         // train.threads
  int buffer_size = 1000000;   // SAC / CleanRL
  int learning_starts = 1000;  // random-action steps before the first update (CleanRL: 5000)
  int updates_per_step = 1;    // gradient steps per env step (SAC)
  int steps_per_epoch = 2000;  // env steps per progress row
  double cost_limit = 25.0;    // per episode (Safety-Gymnasium)
  // Finished episodes in the multipliers' estimate (sac-lag: their mean cost; wcsac: at least
  // 10 / risk.alpha of them, so that the CVaR rests on at least 10 tail episodes).
  int episode_window = 20;
  // Finite-horizon critics (Pardo et al. 2018), as the on-policy learners' algo.critic_time:
  // every critic sees the time left (T - t) / T after the observation (the actor does not), and
  // a transition that reaches the time limit is terminal for the targets; an instability cut-off
  // still bootstraps from its final observation.
  bool critic_time = true;
  SacOptions sac;
  // Every field once, under its whole key: the field, a one-line doc (provenance above and in
  // sac.h); wcsac's own keys in WcsacFields.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("train.num_envs", num_envs, "parallel training envs");
    v("train.threads", num_threads, "env stepping threads");
    v("train.cost_limit", cost_limit, "d, the limit on the mean episode cost (Safety-Gymnasium)");
    v("algo.buffer_size", buffer_size, "replay capacity in transitions (SAC, CleanRL)");
    v("algo.learning_starts", learning_starts, "random-action steps before the first update");
    v("algo.updates_per_step", updates_per_step, "gradient steps per env step (SAC)");
    v("algo.steps_per_epoch", steps_per_epoch, "env steps per progress row and dual update");
    v("algo.episode_window", episode_window, "finished episodes in the multipliers' estimate");
    v("algo.step_dual", sac.step_dual,
      "multipliers per gradient step on the batch's R_k - d_step (WCSAC's code) instead");
    v("algo.critic_time", critic_time,
      "critics see the time left (T - t)/T, time-limit ends terminal (Pardo et al. 2018)");
    v("algo.batch_size", sac.batch_size, "replay minibatch (SAC)");
    v("algo.gamma", sac.gamma, "reward discount (SAC)");
    v("algo.cost_gamma", sac.cost_gamma, "cost discount (WCSAC)");
    v("algo.tau", sac.tau, "target-network smoothing (SAC)");
    v("algo.hidden", sac.actor.hidden, "actor hidden layers");
    v("algo.critic_hidden", sac.critic_hidden, "critic hidden layers");
    v("algo.lr", sac.actor_adam.lr, "actor Adam step size (SAC Table 1)");
    v("algo.critic_lr", sac.critic_adam.lr, "critic Adam step size (SAC Table 1)");
    v("algo.alpha_lr", sac.alpha_adam.lr, "temperature Adam step size (SAC Table 1)");
    v("algo.init_alpha", sac.init_alpha, "initial temperature (CleanRL: log alpha = 0)");
    v("algo.autotune_alpha", sac.autotune_alpha, "tune alpha to the target entropy (SAC sec. 5)");
    v("algo.normalize_lagrangian", sac.normalize_lagrangian,
      "divide the actor loss by 1 + sum lambda (OmniSafe)");
  }
  template <typename Visitor>
  void WcsacFields(Visitor& v) {
    v("algo.num_quantiles", sac.num_quantiles, "atoms per quantile critic (TQC)");
    v("algo.tqc_drop", sac.tqc_drop, "atoms dropped per net from the pooled target (TQC)");
    v("algo.kappa", sac.kappa, "quantile Huber threshold (QR-DQN)");
    v("risk.alpha", sac.cvar_alpha, "upper-tail mass of the cost CVaR the limit bounds");
  }
  core::Status Validate() const;
};

// True for the algorithms this trainer runs: "sac-lag", "wcsac".
bool IsOffPolicyAlgo(const std::string& name);
// Sets options->sac.distributional for "sac-lag" or "wcsac".
core::Status ConfigureOffPolicyAlgo(const std::string& name, OffPolicyOptions* options);
// SAC needs a continuous action box; names train.algo otherwise.
core::Status CheckOffPolicyEnv(const envs::EnvSpec& spec);

// a_env = low + (a + 1) (high - low) / 2 for a in [-1, 1] (act_dim x B), column by column.
void RescaleActions(const envs::EnvSpec& spec, ConstMatrixRef<float> unit, MatrixRef<float> env);

// The deterministic policy tanh(mu(s)) of an off-policy run in env units, for one observation
// at a time, without allocation. Holds its own parameters ("policy/params" of a checkpoint).
class OffPolicyPolicy final : public DeployedPolicy {
 public:
  OffPolicyPolicy(const envs::EnvSpec& spec, const SacOptions& options);
  core::Vector<float>& params() { return params_; }
  // "policy/params" of a checkpoint written by OffPolicyTrainer.
  std::vector<core::TensorRef> Tensors() override;
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) override;
  // tanh(mu + sigma eps), eps ~ N(0, I) from rng: the policy the constraint was imposed on in
  // training (SAC's exploration), in env units.
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) override;
  std::vector<double> CostAtoms(const core::Vector<float>&) override { return {}; }
  // tanh(mu(obs)), the unit action before rescaling.
  int feature_dim() const override { return spec_.act_dim; }
  void Features(const core::Vector<float>& obs, core::Vector<float>& f) override;
  void FeaturesVjp(const core::Vector<float>& d_f, core::Vector<float>& d_obs) override;
  // RescaleActions: low + (f + 1) (high - low) / 2.
  void FeatureScale(core::Vector<float>& scale, core::Vector<float>& shift) const override {
    scale = 0.5f * (spec_.act_high - spec_.act_low);
    shift = 0.5f * (spec_.act_high + spec_.act_low);
  }

 private:
  envs::EnvSpec spec_;
  SquashedGaussianActor<float> actor_;
  core::Vector<float> params_;
  SacActorWorkspace<float> ws_;
  core::Matrix<float> obs_, unit_, env_, eps_;  // batch of one
  core::RowVector<float> logp_;
};

class OffPolicyTrainer final : public Algorithm {
 public:
  OffPolicyTrainer(std::vector<std::unique_ptr<envs::Env>> envs, const OffPolicyOptions& options,
                   std::uint64_t seed);

  // Trains until at least total_steps env steps (whole vector steps); one logger row per epoch
  // and one for a final partial epoch. Can be called again to continue.
  TrainSummary Train(std::int64_t total_steps, core::Logger* logger,
                     const EpochHook& epoch_end = {}) override;

  SacAgent<float>& agent() { return agent_; }
  const core::ReplayBuffer& replay() const { return replay_; }
  // The deterministic action tanh(mu(s)) in env units for one raw observation.
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) override;
  // OffPolicyPolicy::SampleAction with the current actor.
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) override;
  std::vector<double> CostAtoms(const core::Vector<float>&) override { return {}; }
  // Everything a checkpoint holds: actor ("policy/params"), critics and their targets, log
  // alpha, multipliers.
  std::vector<core::TensorRef> Tensors() override;
  const TrainSummary& summary() const override { return summary_; }
  // Includes the filled part of the replay buffer (up to algo.buffer_size transitions).
  void SaveState(core::StateWriter& w) override;
  core::Status LoadState(core::StateReader& r) override;
  // The training envs (e.g. to put a shield between the policy and them).
  envs::VectorEnv& vector_env() override { return venv_; }
  double multiplier(int k) const { return agent_.lambda(k); }

 private:
  // One vector step of every env, its transitions stored, and the gradient steps that follow;
  // false (summary_.diverged set) if an env rejected a non-finite action.
  bool Step();
  // summary_.diverged from the epoch's losses and the parameters ("" while all are finite).
  void CheckFinite();

  OffPolicyOptions options_;
  core::Rng rng_;
  envs::VectorEnv venv_;
  SacAgent<float> agent_;
  core::ReplayBuffer replay_;
  core::ReplayBatch batch_;
  core::Rng sample_rng_, replay_rng_;  // actions; batch indices
  core::Matrix<float> obs_, unit_actions_, env_actions_, eps_, next_obs_;
  core::Vector<float> critic_obs_, next_critic_obs_;  // (obs_dim + critic_extra) s, s' as stored
  std::vector<int> episode_length_;                   // per env: steps taken in the current episode
  core::RowVector<float> logp_;
  envs::VectorStepOutput step_out_;
  SacActorWorkspace<float> act_ws_;
  std::vector<double> episode_return_, episode_cost_, epoch_returns_, epoch_costs_;
  core::Matrix<double> episode_channel_cost_;               // (K x N) running cost per channel
  core::Vector<double> finished_channel_costs_, estimate_;  // (K) scratch; the last estimates
  EpisodeWindow window_;                                    // the multipliers' recent episodes
  risk::RiskMeasure cost_cvar_;                     // wcsac's estimate: upper-tail CVaR_alpha
  std::vector<double> tail_sorted_, tail_weights_;  // its scratch (reserved)
  // Once per epoch with a finished episode (not with step_dual): estimate_ from window_, then
  // every multiplier's update against d.
  void UpdateMultipliers();
  SacStats last_stats_;
  double stats_sum_[5] = {0, 0, 0, 0, 0};  // q, cost q, actor loss, entropy, cost risk
  int stats_count_ = 0;
  TrainSummary summary_;
  core::Vector<float> lambdas_;  // (num_costs) for checkpoints
  OffPolicyPolicy eval_;         // Act(): batch of one, with the trainer's current parameters
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_OFF_POLICY_H_
