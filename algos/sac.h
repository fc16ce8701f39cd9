// Soft actor-critic with cost critics and Lagrange multipliers: one gradient step of `sac-lag`
// and `wcsac` from a replay batch. The collection loop around it is algos/off_policy.h.
//
// SAC (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications", arXiv:1812.05905;
// equation numbers are that paper's). The actor is a tanh-squashed Gaussian with a
// state-dependent std, sampled by reparameterisation (sec. 4.2, eq. 11):
//   a = tanh(u), u = mu(s) + sigma(s) eps, eps ~ N(0, I),
//   log pi(a|s) = sum_j [log N(u_j; mu_j, sigma_j) - log(1 - tanh(u_j)^2)]   (appendix C, eq. 21)
// Twin reward critics Q_1, Q_2 with Polyak-averaged target copies Qbar_j (eqs. 5-6, with the
// clipped double-Q of Fujimoto et al. 2018 that sec. 5 and the authors' code use):
//   J_Q = (1/2) E[(Q_j(s, a) - y)^2],
//   y = r + gamma (1 - done) (min_j Qbar_j(s', a') - alpha log pi(a'|s')),  a' ~ pi(.|s'),
// and Qbar <- (1 - tau) Qbar + tau Q after every gradient step.
// Temperature (eq. 18), optimised over log alpha: J(alpha) = E[-alpha (log pi(a|s) + Hbar)],
// target entropy Hbar = -act_dim (sec. 5), so dJ/dlog alpha = -alpha (E[log pi] + Hbar).
//
// Costs (every cost channel k): a cost critic C_k with its own target net, trained on
//   y_c = c_k + gamma_c (1 - done) Cbar_k(s', a')  (no entropy term: the cost is not softened),
// and the Lagrangian actor loss, per sample of the batch, with a~ = tanh(mu + sigma eps) fresh,
//   L_pi = [alpha log pi(a~|s) - Q_r(s, a~) + sum_k lambda_k R_k(s, a~)] / (1 + sum_k lambda_k),
// where the normalisation by 1 + sum lambda (algo.normalize_lagrangian, on by default) follows
// OmniSafe's SACLag: it keeps the actor's gradient scale bounded as lambda grows (the entropy
// term is scaled too, which the temperature tuning then compensates). The multipliers constrain
// the episode cost the limit d is about: once per epoch, the trainer (algos/off_policy.h) gives
// each the measured cost of the recent finished episodes (sac-lag: their mean; wcsac: their
// upper-tail CVaR_alpha) against d, with the DualUpdate component that lagrange.method chooses
// (algos/dual_update.h; Adam ascent by default). The critic R_k enters only the actor's
// gradient (pessimistic for wcsac: its CVaR). The former rule, one update per gradient step on
//   lambda_k <- max(0, lambda_k + step(mean_batch R_k(s, a~) - d_step)),
// with d_step = d (1 - gamma_c^T) / ((1 - gamma_c) T) (WCSAC, Yang et al. 2021, sec. 5, and its
// code: the budget of a policy that spends d evenly over T steps), is SacOptions::step_dual: it
// bounds an average over replay states of the critic's cost-to-go, which equals the episode
// cost's budget only if the critic is right at every replayed state and the states are those
// of the current policy at the episode's start; neither holds (a finite-horizon critic's
// cost-to-go at time t is that of T - t steps, so the replay average is about half the episode
// cost).
//   sac-lag: Q_r = min(Q_1, Q_2), R_k = C_k (scalar critics): SAC-Lagrangian, the risk-neutral
//            baseline of Yang et al. 2021 (WCSAC at alpha = 1) and OmniSafe's SACLag.
//   wcsac:   Worst-Case SAC (Yang et al. 2021 AAAI, "WCSAC: Worst-Case Soft Actor Critic for
//            Safety-Constrained Reinforcement Learning"; quantile safety critic as in the
//            extension, Yang et al. 2022, "Safety-constrained reinforcement learning with a
//            distributional safety critic", Machine Learning). Every critic is a
//            risk::QuantileCritic of N sorted atoms (cumulative softplus, so the atoms are sorted
//            by construction). The cost risk is the upper-tail CVaR at risk.alpha,
//              R_k(s, a) = CVaR_alpha(Z_c,k(s, a)) = sum_i w_i q_i(s, a),
//            with fixed weights w (risk::RiskMeasure::Weights; the atoms are sorted, so CVaR is
//            linear in them): dR/dq = w, and dR/da = w^T dq/da flows back through the critic's
//            action input into the reparameterised action. (The 2021 paper fits a Gaussian
//            cost-return law with mean and variance critics; the extension uses quantiles
//            (IQN there, fixed midpoint fractions here).) Cost targets y_c,i = c + gamma_c (1 -
//            done) zbar_c,i(s', a') for every target atom, fitted with the quantile Huber loss
//            (kappa 1, QR-DQN eq. 10, risk/quantile.h). Reward critics: twin quantile critics
//            with truncated-mixture targets (TQC, Kuznetsov et al. 2020, "Controlling
//            Overestimation Bias with Truncated Mixture of Continuous Distributional Quantile
//            Critics", sec. 3): the 2N atoms of both target nets at (s', a') are pooled and
//            sorted, the largest 2 d are dropped (d = algo.tqc_drop per net), and
//              y_m = r + gamma (1 - done) (z_(m) - alpha log pi(a'|s')),  m = 1..2N - 2d
//            (the entropy term comes off every atom); each net regresses all its atoms on all
//            M targets. Dropping the top of the pooled mixture counters the overestimation a
//            maximising actor causes, playing the role of clipped double-Q's min; d = 0 keeps
//            the whole mixture. Q_r = mean of all 2N atoms of both nets (TQC's actor).
//
// Defaults and their provenance (SAC = the SAC paper, Table 1 / sec. 5; CleanRL =
// sac_continuous_action.py):
//   lr 3e-4 for actor, critics and temperature (SAC; CleanRL uses 1e-3 for the critics), Adam;
//   batch 256, gamma 0.99, tau 0.005, target update every step, one gradient step per env
//   step (SAC); initial alpha 1 (log alpha = 0, CleanRL); log sigma = -5 + 3.5 (tanh(x) + 1) in
//   [-5, 2] (CleanRL; smooth, unlike SpinningUp's clamp); hidden layers ReLU, 2 x 256 in SAC,
//   2 x 64 here: our tasks have 2-17 dimensional states and env steps of microseconds, so the
//   update is the whole cost, and at batch 256 a gradient step with 2 x 64 networks is about 8x
//   (sac-lag) and 3.5x (wcsac, where the O(N M B) quantile losses weigh more) faster than with
//   2 x 256 (measured: 1124 vs 135 and 371 vs 102 updates/s, release build, one core);
//   N = 25 atoms and d = 2 per net (TQC's setting for most MuJoCo tasks), kappa 1 (QR-DQN);
//   risk.alpha 0.1 (WCSAC's most risk-averse level); multiplier: Adam at lr 3e-4 per gradient
//   step (our choice, the temperature's rate: lambda moves about 0.3 per 1000 steps while the
//   constraint is violated; the on-policy 0.035 is per epoch of thousands of steps); the other
//   methods' rates that accumulate per update get the same per-step value (our choice):
//   optimistic lr, augmented penalty and PID Ki 3e-4, the rest their components' defaults.
//
// Known behaviour (measured on point-circle, README): the actor minimises lambda R, so it
// drifts towards actions where the cost critic underestimates; the batch estimate then sits at
// d_step while true episode costs exceed d. The upper-tail CVaR of wcsac offsets part of this
// (less cost during training), not all of it.
//
// Params vs state: options and network layouts are fixed at construction; parameters,
// optimiser moments, multipliers and every per-batch buffer live in the agent, preallocated
// for algo.batch_size, so Update does not allocate. Scalar is float for training and double for
// the finite-difference gradient checks.
#ifndef TAILSAFE_ALGOS_SAC_H_
#define TAILSAFE_ALGOS_SAC_H_

#include <cstdint>
#include <vector>

#include "algos/dual_update.h"
#include "core/optim.h"
#include "core/rollout.h"
#include "risk/quantile.h"

namespace tailsafe::algos {

using core::ConstMatrixRef;
using core::ConstRowVectorRef;
using core::MatrixRef;
using core::RowVectorRef;

// ---------------------------------------------------------------------------------------------
// Math

// d_step = d (1 - gamma^T) / ((1 - gamma) T), and d for gamma = 1 (see above).
double PerStepCostBudget(double episode_limit, double gamma, int horizon);

// target <- (1 - tau) target + tau online (Polyak averaging of the target networks).
template <typename S>
void PolyakUpdate(S tau, core::ConstVectorRef<S> online, core::VectorRef<S> target);

// J(log alpha) = -exp(log alpha) (mean_logp + target_entropy) (eq. 18); returns J and writes
// dJ/dlog alpha into grad.
double TemperatureLoss(double log_alpha, double mean_logp, double target_entropy, double* grad);

// Clipped double-Q soft targets (1 x B): y = r + gamma (1 - done) (min(q1, q2) - alpha logp_next).
template <typename S>
void SoftTdTargets(ConstRowVectorRef<S> rewards, ConstRowVectorRef<S> terminated,
                   ConstMatrixRef<S> q1, ConstMatrixRef<S> q2, ConstRowVectorRef<S> logp_next,
                   S alpha, S gamma, MatrixRef<S> targets);

// TQC targets ((2N - 2 drop) x B, sorted per column) from the sorted atoms (N x B) of two target
// nets: merge each column's 2N atoms into `pooled` (2N x B scratch), keep the smallest
// 2N - 2 drop, subtract alpha logp_next and apply y = r + gamma (1 - done) z.
template <typename S>
void TruncatedMixtureTargets(ConstRowVectorRef<S> rewards, ConstRowVectorRef<S> terminated,
                             ConstMatrixRef<S> atoms1, ConstMatrixRef<S> atoms2,
                             ConstRowVectorRef<S> logp_next, S alpha, S gamma, int drop_per_net,
                             MatrixRef<S> pooled, MatrixRef<S> targets);

// L = (1/2B) sum (q - y)^2 over a (1 x B) batch; writes dL/dq = (q - y) / B.
template <typename S>
double SquaredTdLoss(ConstMatrixRef<S> q, ConstMatrixRef<S> targets, MatrixRef<S> grad);

// ---------------------------------------------------------------------------------------------
// Actor: tanh-squashed Gaussian with state-dependent std. The network maps s to
// [mu (act_dim); x (act_dim)], log sigma = lo + (hi - lo) (tanh(x) + 1) / 2.

struct SacActorOptions {
  std::vector<int> hidden = {64, 64};
  core::Activation activation = core::Activation::kRelu;  // SAC
  double log_std_min = -5.0, log_std_max = 2.0;           // CleanRL
};

template <typename S>
struct SacActorWorkspace {
  core::MlpWorkspace<S> net;
  core::Matrix<S> d_out;  // (2 act_dim x max_batch)
  int batch() const { return net.batch; }
};

template <typename S>
class SquashedGaussianActor {
 public:
  SquashedGaussianActor(int obs_dim, int act_dim, const SacActorOptions& options);
  int obs_dim() const { return net_.input_dim(); }
  int act_dim() const { return act_dim_; }
  int num_params() const { return net_.num_params(); }
  const core::Mlp<S>& net() const { return net_; }

  // Orthogonal init, hidden gain sqrt(2), output gain 0.01: mu ~ 0 and log sigma ~ the middle
  // of its range at the start.
  void Init(core::VectorRef<S> params, core::Rng& rng) const;
  SacActorWorkspace<S> MakeWorkspace(int max_batch) const;
  void Forward(const S* params, ConstMatrixRef<S> obs, SacActorWorkspace<S>& ws) const;
  // Reparameterised sample for the last Forward: action = tanh(mu + sigma eps) (act_dim x B),
  // logp = log pi(action | s) with the tanh correction (eq. 21).
  void Sample(const SacActorWorkspace<S>& ws, ConstMatrixRef<S> eps, MatrixRef<S> action,
              RowVectorRef<S> logp) const;
  // The deterministic action tanh(mu).
  void Mode(const SacActorWorkspace<S>& ws, MatrixRef<S> action) const;
  // grad = d/dparams [sum_ij d_action_ij action_ij + sum_i d_logp_i logp_i] along the path of
  // Sample with the same eps.
  void Backward(const S* params, SacActorWorkspace<S>& ws, ConstMatrixRef<S> eps,
                ConstMatrixRef<S> d_action, ConstRowVectorRef<S> d_logp, S* grad) const;

 private:
  int act_dim_;
  SacActorOptions options_;
  core::Mlp<S> net_;
};

// ---------------------------------------------------------------------------------------------
// The agent: actor, twin reward critics, cost critics, their targets and optimisers, the
// temperature and the multipliers.

struct SacOptions {
  bool distributional = false;  // wcsac: quantile critics, TQC targets, CVaR cost risk
  int batch_size = 256;         // SAC
  double gamma = 0.99;          // SAC
  double cost_gamma = 0.99;     // as gamma (WCSAC)
  double tau = 0.005;           // SAC target smoothing
  SacActorOptions actor;
  std::vector<int> critic_hidden = {64, 64};  // reward and cost critics (SAC: 2 x 256)
  core::Activation critic_activation = core::Activation::kRelu;
  core::AdamOptions actor_adam{3e-4, 0.9, 0.999, 1e-8};  // SAC Table 1; PyTorch's eps
  core::AdamOptions critic_adam{3e-4, 0.9, 0.999, 1e-8};
  core::AdamOptions alpha_adam{3e-4, 0.9, 0.999, 1e-8};
  double init_alpha = 1.0;           // CleanRL: log alpha = 0
  bool autotune_alpha = true;        // SAC sec. 5; false keeps alpha = init_alpha
  bool normalize_lagrangian = true;  // divide the actor loss by 1 + sum lambda (OmniSafe)
  int num_quantiles = 25;            // wcsac: atoms per critic (TQC)
  int tqc_drop = 2;                  // wcsac: atoms dropped per net from the pooled target (TQC)
  double kappa = 1.0;                // wcsac: quantile Huber threshold (QR-DQN)
  double cvar_alpha = 0.1;           // wcsac: upper-tail mass of the cost CVaR (risk.alpha)
  // Critic inputs between the observation and the action that the actor does not see: the
  // replay's observations have obs_dim + critic_extra rows, the last ones the time left
  // (OffPolicyOptions::critic_time). Set by the trainer.
  int critic_extra = 0;
  // Where the multipliers' constraint estimate comes from. false (default): the trainer's
  // measured cost of its recent finished episodes against the per-episode limit d, once per
  // epoch (OffPolicyTrainer; UpdateMultiplier). true: every gradient step, the batch's
  // mean R_k(s, a~) against d_step (the rule of WCSAC's code): it constrains an average over
  // replay states of the critic's cost-to-go, not the episode cost (measured on point-circle:
  // the estimate sat at d_step while episodes cost 39-187 against d = 25).
  bool step_dual = false;
  // lagrange.method and its keys. Per epoch (the default): the on-policy components' defaults
  // (Adam ascent at lr 0.035); with step_dual every gradient step updates them, and their rates
  // should be per-step ones (the former defaults: Adam lr 3e-4).
  DualOptions lagrange;
  core::Status Validate() const;
};

// Means over the batch of one Update.
struct SacStats {
  double q_loss = 0;       // reward critics, summed over the two nets
  double cost_q_loss = 0;  // cost critics, summed over channels
  double actor_loss = 0;
  double alpha = 0;      // temperature used in this step
  double entropy = 0;    // -E[log pi(a~|s)]
  double cost_risk = 0;  // channel 0: mean_batch R_0(s, a~) (Q_c or CVaR), the constraint
  double lambda = 0;     // channel 0 after the step
};

// What ActorLoss reports besides the loss.
struct ActorLossInfo {
  double mean_logp = 0;
  core::Vector<double> cost_risk;  // (num_costs) mean_batch R_k(s, a~)
};

template <typename S>
class SacAgent {
 public:
  // cost_budget is d_step (PerStepCostBudget); seed feeds the init and the sampling noise.
  SacAgent(int obs_dim, int act_dim, int num_costs, const SacOptions& options, double cost_budget,
           std::uint64_t seed);

  // One gradient step: critics, actor, temperature, multipliers, targets (in that order, as in
  // CleanRL). batch.obs.cols() must equal options.batch_size.
  SacStats Update(const core::ReplayBatch& batch);

  // L_pi at (obs (obs_dim x B), eps (act_dim x B)) with the current critics, alpha and
  // lambdas, for actor parameters `params`; with grad, writes dL_pi/dparams (num actor params).
  // The critics' extra inputs (critic_extra) are the last batch's (Update's).
  double ActorLoss(const S* params, ConstMatrixRef<S> obs, ConstMatrixRef<S> eps, S* grad,
                   ActorLossInfo* info);
  // Per-sample cost risk R_k(s, a) (1 x B) of channel k (C_k, or CVaR_alpha of its atoms);
  // with d_action, also d(sum_i R_k,i)/d action (act_dim x B) through the critic.
  void CostRisk(int k, ConstMatrixRef<S> obs, ConstMatrixRef<S> action, RowVectorRef<S> risk,
                core::Matrix<S>* d_action);

  const SacOptions& options() const { return options_; }
  const SquashedGaussianActor<S>& actor() const { return actor_; }
  const risk::QuantileCritic<S>& critic() const { return critic_; }
  int num_costs() const { return static_cast<int>(cost_params_.size()); }
  double cost_budget() const { return cost_budget_; }
  core::Vector<S>& actor_params() { return actor_params_; }
  core::Vector<S>& reward_params(int j) { return reward_params_[j]; }
  core::Vector<S>& reward_target(int j) { return reward_target_[j]; }
  core::Vector<S>& cost_params(int k) { return cost_params_[k]; }
  core::Vector<S>& cost_target(int k) { return cost_target_[k]; }
  core::Vector<double>& log_alpha() { return log_alpha_; }  // (1)
  double alpha() const;
  double lambda(int k) const { return lagrange_[k].value(); }
  // One update of channel k's multiplier with the estimate J against the limit (the trainer's
  // episode-cost rule; options().step_dual = false).
  void UpdateMultiplier(int k, double estimate, double limit) {
    lagrange_[k].Update(estimate, limit);
  }
  void set_lambda(int k, double v) { lagrange_[k].Set(v); }
  // Draws standard normals into eps (the agent's noise stream).
  void DrawNoise(MatrixRef<S> eps);

  // The mutable state (parameters and optimiser moments), for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(rng_, actor_params_, reward_params_, reward_target_, cost_params_, cost_target_, actor_opt_,
      reward_opts_, cost_opts_, log_alpha_, alpha_opt_, lagrange_);
  }

 private:
  void LoadBatch(const core::ReplayBatch& batch);
  double UpdateRewardCritics();
  double UpdateCostCritics();

  SacOptions options_;
  int obs_dim_, act_dim_, batch_;
  double cost_budget_;
  core::Rng rng_;
  SquashedGaussianActor<S> actor_;
  risk::QuantileCritic<S> critic_;  // one layout for every critic: (obs + act) -> N atoms
  core::Vector<S> actor_params_, actor_grad_, critic_grad_;
  std::vector<core::Vector<S>> reward_params_, reward_target_, cost_params_, cost_target_;
  core::Adam<S> actor_opt_;
  std::vector<core::Adam<S>> reward_opts_, cost_opts_;
  core::Vector<double> log_alpha_;
  core::Adam<double> alpha_opt_;
  std::vector<DualUpdate> lagrange_;
  double target_entropy_;
  core::Vector<S> reward_weights_, cost_weights_, scaled_weights_;  // (N) mean, risk, scratch
  // Workspaces and batch buffers, all (rows x batch_size).
  SacActorWorkspace<S> actor_ws_;
  risk::QuantileCriticWorkspace<S> critic_ws_[2];
  core::Matrix<S> obs_, next_obs_, costs_, sa_, sa_next_, sa_pi_;
  core::Matrix<S> time_, next_time_;  // (critic_extra x B) the critic-only inputs of s and s'
  core::Matrix<S> eps_, next_eps_, next_action_, pi_action_, d_action_;
  core::Matrix<S> next_atoms_[2], pooled_, targets_, cost_targets_, d_atoms_;
  core::RowVector<S> rewards_, terminated_, cost_row_, next_logp_, logp_, d_logp_, risk_;
  ActorLossInfo info_;
  core::Vector<double> alpha_grad_;  // (1)
};

extern template class SquashedGaussianActor<float>;
extern template class SquashedGaussianActor<double>;
extern template class SacAgent<float>;
extern template class SacAgent<double>;

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_SAC_H_
