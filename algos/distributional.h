// Distributional (quantile) critics for the on-policy trainer: `dppo-lag`.
//
// How the risk of the distribution enters (the choices, and where they come from):
// - Critics. Z_r(s) and, per cost channel, Z_c(s) are quantile critics (N monotone atoms,
//   risk/quantile.h) regressed with the quantile Huber loss (QR-DQN, Dabney et al. 2018a, eq. 10)
//   on atom-wise lambda-returns computed once per epoch from the atoms seen at collection (the
//   on-policy analogue of a frozen target network; QuantileLambdaReturns). Their means are the
//   GAE baselines of the expectation parts.
// - Advantages. The likelihood-ratio gradient of a distortion risk measure
//   rho_g(X) = int F^-1(u) dg(u) is  grad rho = E[psi(X) grad log p(X)],  with the influence
//   function  psi(x) = int_{-inf}^x g'(F(y)) dy  (up to a constant; Vijayan & Prashanth 2021,
//   "Likelihood ratio-based policy gradient methods for distorted risk measures", Thm. 1; for
//   CVaR it is Tamar et al. 2015's (x - VaR_a) 1{x <= VaR_a} / a). dppo-lag applies it per
//   visited state with the critic's step CDF F of Z(s_t) and a sample G_t of the return-to-go
//   (the next point says which):
//     A_t = psi_t(G_t) - (1/N) sum_j psi_t(q_j(s_t))          (the atoms' mean as baseline),
//   psi_t piecewise linear between atoms: between atoms k and k + 1 its slope is the mean slope of
//   g over [(k - 1/2)/N, (k + 1/2)/N], which is exact for the law whose quantile function
//   interpolates the atoms linearly between the fractions (k - 1/2)/N they are trained at (below
//   the first and above the last atom, the slope over the outer half-intervals). For the
//   expectation psi(x) = x and A_t is the ordinary advantage; for the entropic measure
//   psi(x) = (exp(beta (x - rho)) - 1) / beta. Returns use the objective (lower tail): per state,
//   the gradient of the risk of the return-to-go from s_t (exact for one-step problems such as
//   risky-bandit; for longer episodes a time-consistent surrogate of the static risk).
// - Which sample of the return. psi is convex (for CVaR a hinge), so psi of a bootstrapped
//   estimate such as the GAE(0.95) lambda-return is biased: the lambda-return mixes in the
//   critic's *mean* at every step, and psi(mean) < E psi by Jensen (with 200 Bernoulli(0.1)
//   costs, a mean critic and CVaR_0.1, E psi(C) = 1.75 while psi of C_<t + G^lambda_t averages
//   0.00 at t = 0). So the sample is the realised (Monte-Carlo) sum of the channel from t to the
//   end of what the rollout saw, and only where the episode continues past the rollout (or past a
//   truncation, for the return) is it completed by the critic's law there, in expectation:
//     psi-target_t = (1/N) sum_j psi(G^obs_t + gamma^m q_j(s_end))   (m steps to s_end),
//   which equals E[psi(G_t) | history] whenever the critic's law at s_end is right, and is psi of
//   the realised sum itself when the episode ended inside the rollout (ApplyRollout).
// - Cost channels (risk.cost_reference = episode, the default) use the static risk of the
//   episode cost C that the limit bounds: grad rho(C) = E[psi_C(C) sum_t grad log pi(a_t|s_t)]
//   (Tamar et al. 2015, Prop. 1 for CVaR; the same theorem for any distortion), psi_C from the
//   empirical law of the channel's last `window` episode costs (the estimator of Tamar et al.,
//   whose VaR is the sample quantile), C = C_<t + C^obs_t, the cost accrued before t plus the
//   realised cost from t on, completed as above only where the episode outlives the rollout (a
//   time-limit truncation ends the episode, and so its cost). The critic enters only through the
//   baseline
//     A_t = psi_C(C) - (1/N) sum_j psi_C(C_<t + q_j(s_t)),
//   which depends on the history, not on a_t, so it leaves the gradient unbiased even when the
//   critic is off. That Monte-Carlo form (risk.psi_lambda = 1) gives every step of an episode
//   the same psi(C) and its variance grows with the episode; the default risk.psi_lambda = 0.95
//   takes GAE(0.95) of the psi-values V_t = (1/N) sum_j psi(C_<t + q_j(s_t)) instead
//   (RiskRolloutInput::psi_lambda): psi still acts only on whole-episode costs, so there is no
//   Jensen gap, but the estimate is now as biased as the critic's law of the cost-to-go is wrong
//   (the trade GAE makes for the reward; Schulman et al. 2016). The per-state form
//   (risk.cost_reference = state) takes psi from the critic's law of Z_c(s_t) and applies it to
//   the realised cost-to-go G_t: the gradient of the per-state CVaR of the cost-to-go (the
//   dynamic risk of WCSAC, Yang et al. 2021), not of the static CVaR of the episode cost that the
//   limit and the multiplier are about, but a dense signal at every state. Measured (README,
//   "dppo-lag's cost reference"): on point-circle at d = 25 the episode form lets 9 of 10 seeds
//   stop circling and the state form 1 of 10 (10/10 within the limit); on cartpole-safe at d = 10
//   the state form balances on every seed. It is not the default because it optimises the wrong
//   risk where the state does not tell the cost-to-go apart: on the five-pull bandit (constant
//   observation) its agents end with the static CVaR_0.1 at 7.5 against the limit 3, where the
//   episode form meets it (tests/integration/distributional_learning_test.cpp), and with the
//   cartpole-safe bonus on the boundary (README "The tail") its mean CVaR_0.1 is 41 against the
//   episode form's 4. With the episode
//   form, until the first episode has finished the per-state form is used. With several cost
//   channels (drone-landing) each channel is referred to the law of its own episode cost (or its
//   own critic), as its multiplier and limit are.
// - Lagrangian. The multiplier follows the static risk of the episode cost that the limit is
//   about: lambda <- [lambda + lr (rho_con(C_1..C_W) - d)]_+ with rho_con estimated by Monte Carlo
//   over the channel's last W finished episodes (the trajectory-level CVaR constraint of Ying et
//   al. 2022, "Towards Safe RL via Constraining Conditional Value-at-Risk"), updated before the
//   policy step with ppo-lag's dual update (lagrange.method).
//   The surrogate is ppo-lag's, (A_r - lambda A_c) / (1 + lambda), with the risk advantages.
// - With rho_obj = rho_con = expectation this is ppo-lag with quantile critics.
// Defaults: N = 25 atoms, kappa = 1 (QR-DQN), cost_gamma = 1 so that Z_c(s_0) is the law of
// the episode cost the limit bounds (what the chance-constraint report compares).
#ifndef TAILSAFE_ALGOS_DISTRIBUTIONAL_H_
#define TAILSAFE_ALGOS_DISTRIBUTIONAL_H_

#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include "core/optim.h"
#include "core/rollout.h"
#include "risk/quantile.h"
#include "risk/risk_measure.h"

namespace tailsafe::algos {

struct DistributionalOptions {
  risk::QuantileCriticOptions critic;  // N = 25 atoms, 2 x 64 tanh
  double kappa = 1.0;                  // quantile Huber threshold (QR-DQN)
  // Risk of the return (lower tail) that the policy maximises; risk.objective.
  risk::RiskOptions objective{risk::RiskKind::kExpectation, risk::Tail::kLower, 1.0};
  // Risk of the cost (upper tail) that the limit bounds; risk.constraint. CVaR_0.1 by default.
  risk::RiskOptions constraint{risk::RiskKind::kCvar, risk::Tail::kUpper, 0.1};
  // Finished episodes in the Monte-Carlo constraint estimate and the episode reference, at least
  // (all of the epoch's when more ended in it; algos/episode_window.h); risk.window. For a CVaR
  // or VaR constraint at least 10 / alpha as well (RiskWindow in dppo_lag.h: 100 at alpha 0.1),
  // so that nu = VaR_alpha and the CVaR rest on ten tail episodes, not three.
  int window = 32;
  // Which CDF the cost channels' psi uses (risk.cost_reference): kEpisode, the empirical law of
  // the last `window` episode costs, applied to cost-so-far + return-to-go (the static risk the
  // limit bounds; default); kState, the critic's law of Z_c(s_t) (per-state, as the objective;
  // measured better on point-circle and cartpole-safe, wrong on the five-pull bandit: see the
  // header comment).
  enum class Reference { kEpisode, kState };
  Reference cost_reference = Reference::kEpisode;
  // risk.psi_lambda in [0, 1]: with the episode reference, the cost advantage is GAE(psi_lambda)
  // over the psi-values V_t = (1/N) sum_j psi(C_<t + q_j(s_t)) (RiskRolloutInput::psi_lambda).
  // 1: the Monte-Carlo form psi(C) - V_t, unbiased whatever the critic. 0.95 (default, as the
  // reward's GAE): biased only by the critic's error in the law of the cost-to-go, and measured
  // on cartpole-safe with the bonus on the boundary (10 seeds, README "The tail") to meet the
  // limit on 10 of 10 seeds where the Monte-Carlo form met it on 5.
  double psi_lambda = 0.95;
  // Every risk.* key once: key, field, one-line doc. risk.alpha is the tail mass of the
  // constraint and the default of the objective's (risk.objective_alpha); risk.beta (entropic)
  // and risk.eta (Wang / CPW / power) apply to both measures.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("risk.constraint", constraint.kind, "risk of the episode cost the limit bounds");
    v("risk.objective", objective.kind, "risk of the return the policy maximises");
    v("risk.alpha", constraint.alpha, "tail mass of the constraint's VaR / CVaR");
    objective.alpha = constraint.alpha;  // the default of the next key
    v("risk.objective_alpha", objective.alpha, "tail mass of the objective (default risk.alpha)");
    v("risk.beta", constraint.beta, "entropic risk parameter of both measures");
    objective.beta = constraint.beta;
    v("risk.eta", constraint.eta, "Wang / CPW / power parameter of both measures");
    objective.eta = constraint.eta;
    v("risk.window", window, "finished episodes in rho_con and the episode reference");
    v("risk.psi_lambda", psi_lambda, "GAE lambda over the psi-values (1: Monte Carlo)");
    v("risk.cost_reference", cost_reference, "law of the cost channels' psi: episode or state");
    v("risk.kappa", kappa, "quantile Huber threshold (QR-DQN)");
    v("risk.num_quantiles", critic.num_quantiles, "atoms per quantile critic");
  }
  core::Status Validate() const;
};
std::vector<std::pair<const char*, DistributionalOptions::Reference>> OptionChoices(
    DistributionalOptions::Reference);

// One channel of a time-major rollout (T steps of N envs, column t * N + e) with the atoms of its
// quantile critic, for RiskAdvantage::ApplyRollout.
struct RiskRolloutInput {
  int num_steps = 0, num_envs = 0;
  const float* values = nullptr;  // (T*N) the channel: reward or cost k per step
  const std::uint8_t* terminated = nullptr;
  const std::uint8_t* truncated = nullptr;
  const core::Matrix<float>* atoms = nullptr;  // (N_q x T*N) Z(s_t)
  const core::Matrix<float>* bootstrap_atoms =
      nullptr;                                      // (N_q x T*N) Z(final obs), where truncated
  const core::Matrix<float>* last_atoms = nullptr;  // (N_q x N) Z(s_T) after the rollout
  float gamma = 1;
  // Episode form only: the advantage is GAE(psi_lambda) over the psi-values
  //   V_t = (1/N) sum_j psi(C_<t + q_j(s_t)),  delta_t = V_t+1 - V_t,  A_t = sum_k lambda^k
  //   delta_t+k
  // with V = psi(C) after the episode's last step and the atoms' completion after the rollout's.
  // psi is applied to whole-episode costs throughout (no psi of a critic mean, so none of the
  // Jensen bias of psi(C_<t + G^lambda_t)); lambda = 1 telescopes to psi(C) - V_t, and lambda < 1
  // trades the critic's error for variance as GAE does (Schulman et al. 2016, eq. 16).
  double psi_lambda = 1;
};

// The per-state risk advantage above for one measure and N atoms (slopes precomputed).
class RiskAdvantage {
 public:
  RiskAdvantage(const risk::RiskMeasure& rho, int num_atoms);
  bool is_mean() const { return mean_; }
  // adv(b) = psi_b(returns(b)) - mean_j psi_b(atoms(j, b)) for sorted atoms (N x B).
  void Apply(core::ConstMatrixRef<float> atoms, const core::RowVector<float>& returns,
             core::RowVector<float>& adv) const;
  // Episode reference (this object built for W = size of the window): with ref the W sorted
  // episode costs and prefix(b) the cost accrued before column b's step,
  //   adv(b) = psi_ref(prefix(b) + returns(b)) - mean_j psi_ref(prefix(b) + atoms(j, b)).
  void ApplyEpisode(const float* ref, core::ConstMatrixRef<float> atoms,
                    const core::RowVector<float>& prefix, const core::RowVector<float>& returns,
                    core::RowVector<float>& adv) const;
  // The same over a whole time-major rollout of one channel (module comment, "Which sample of
  // the return"): the target is psi of the realised sum from each step to the end of what the
  // rollout saw, completed in expectation over the atoms where the episode goes on. With ref
  // (W sorted episode costs; this object built for W) and prefix (cost before each step), the
  // episode form, gamma = 1 and a truncation ends the sum; without, the per-state form on the
  // atoms of Z(s_t) with discount gamma, bootstrapping at truncations as the value targets do.
  void ApplyRollout(const RiskRolloutInput& in, const float* ref,
                    const core::RowVector<float>* prefix, core::RowVector<float>& adv) const;
  // psi for one column (exposed for tests).
  double Psi(const float* atoms, double x) const;
  int num_atoms() const { return n_; }

 private:
  const risk::RiskMeasure& rho_;
  int n_;
  bool mean_;
  // slope_[k]: below atom 1 (k = 0), between atoms k and k + 1, above N
  std::vector<double> slope_;
  mutable std::vector<double> cum_;  // ApplyRollout's scratch: psi at the reference's atoms
};

// The critic's chance-constraint prediction against Monte-Carlo evaluation episodes: the law of
// the episode cost predicted at the episodes' initial states is the mixture of Z_c(s_0) over
// them (equal weights), so P(C > d) is the mean exceedance of each state's atoms and CVaR is the
// upper-tail CVaR of the pooled atoms.
struct ChanceConstraintReport {
  double limit = 0, alpha = 0.1;
  double predicted_exceed = 0, predicted_cvar = 0, predicted_mean = 0;
  double mc_exceed = 0, mc_cvar = 0, mc_mean = 0;
  int episodes = 0, atoms = 0;
};
core::Result<ChanceConstraintReport> CompareCostTail(
    const std::vector<std::vector<double>>& initial_atoms, const std::vector<double>& episode_costs,
    double alpha, double limit);

// The reward and cost quantile critics of dppo-lag, their optimisers and minibatch buffers.
class QuantileCriticSet {
 public:
  QuantileCriticSet(int obs_dim, int num_costs, const DistributionalOptions& options,
                    const core::AdamOptions& adam, int max_minibatch, core::Rng& rng);

  int num_quantiles() const { return critic_.num_quantiles(); }
  int num_costs() const { return static_cast<int>(cost_params_.size()); }
  const risk::QuantileCritic<float>& critic() const { return critic_; }
  core::Vector<float>& reward_params() { return reward_params_; }
  core::Vector<float>& cost_params(int k) { return cost_params_[k]; }
  // Sets the optimisers' step size to scale times the configured one (learning-rate annealing).
  void ScaleLearningRates(double scale);

  // Minibatch step of every critic on rollout columns indices[0..batch): quantile Huber loss of
  // the atoms at obs against the target atoms (N x T*E each; targets[0] the reward's, targets[1 +
  // k] cost k's). Returns the summed losses. part: every critic, only the reward critic, or only
  // the cost critics; the reward and cost parts use separate scratch buffers, so two threads may
  // fit them at the same time.
  enum class Part { kAll, kReward, kCosts };
  double FitMinibatch(const core::Matrix<float>& obs,
                      const std::vector<core::Matrix<float>>& targets, const int* indices,
                      int batch, float max_grad_norm, Part part = Part::kAll);

  // The mutable state (parameters and optimiser moments), for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(reward_params_, cost_params_, reward_opt_, cost_opts_);
  }

 private:
  DistributionalOptions options_;
  double lr_;  // the configured step size
  risk::QuantileCritic<float> critic_;
  core::Vector<float> reward_params_;
  std::vector<core::Vector<float>> cost_params_;
  core::Adam<float> reward_opt_;
  std::vector<core::Adam<float>> cost_opts_;
  struct Scratch {
    core::Vector<float> grad;
    risk::QuantileCriticWorkspace<float> ws;
    core::Matrix<float> mb_obs, mb_targets, d_atoms;
  };
  Scratch scratch_[2];  // [0]: reward (and kAll), [1]: costs
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_DISTRIBUTIONAL_H_
