// Distributional (quantile) critics for the on-policy trainer: `dppo-lag`.
//
// How the risk of the distribution enters (the choices, and where they come from):
// - Critics. Z_r(s) and, per cost channel, Z_c(s) are quantile critics (N monotone atoms,
//   risk/quantile.h) regressed with the quantile Huber loss (QR-DQN, Dabney et al. 2018a, eq. 10)
//   on atom-wise lambda-returns computed once per epoch from the atoms seen at collection (the
//   on-policy analogue of a frozen target network; QuantileLambdaReturns).
// - Advantages. The scalar baselines of GAE become risk values of the critics' distributions,
//   V_r(s) = rho_obj(Z_r(s)) (lower tail) and V_c(s) = rho_con(Z_c(s)) (upper tail), so
//     delta_t = r_t + gamma rho(Z(s_{t+1})) - rho(Z(s_t)),   A_t = sum_l (gamma lambda)^l delta_{t+l}.
//   This is the risk-sensitive critic of Worst-Case SAC (Yang et al. 2021, "WCSAC", eq. 9: the
//   actor is penalised by CVaR_alpha of the cost critic's distribution instead of its mean),
//   carried to an on-policy actor: the risk measure is applied per state (a dynamic,
//   nested approximation), not to the whole episode.
// - Lagrangian. The multiplier follows the static risk of the episode cost that the limit is
//   about: lambda <- [lambda + lr (rho_con(C_1..C_W) - d)]_+ with rho_con estimated by Monte Carlo
//   over the last W finished episodes (the trajectory-level CVaR constraint of Ying et al. 2022,
//   "Towards Safe RL via Constraining Conditional Value-at-Risk", whose CPPO penalises
//   CVaR_alpha of the episode cost), with the same Adam ascent as ppo-lag. The surrogate is
//   ppo-lag's, (A_r - lambda A_c) / (1 + lambda), with the risk advantages above.
// - With rho_obj = rho_con = expectation, this is ppo-lag with quantile critics (their mean is
//   the value), which is what `risk.objective = mean`, `risk.constraint = mean` give.
// Defaults: N = 25 atoms, kappa = 1 (QR-DQN), cost_gamma = 1 so that Z_c(s_0) is the law of
// the episode cost the limit bounds (what eval's chance-constraint report compares).
#ifndef TAILSAFE_ALGOS_DISTRIBUTIONAL_H_
#define TAILSAFE_ALGOS_DISTRIBUTIONAL_H_

#include <deque>
#include <string>
#include <vector>

#include "core/optim.h"
#include "core/rollout.h"
#include "risk/quantile.h"
#include "risk/risk_measure.h"

namespace tailsafe::algos {

struct DistributionalOptions {
  risk::QuantileCriticOptions critic;  // N = 25 atoms, 2 x 64 tanh
  float kappa = 1.0f;                  // quantile Huber threshold (QR-DQN)
  // Risk of the return (lower tail) that the policy maximises; risk.objective.
  risk::RiskOptions objective{risk::RiskKind::kExpectation, risk::Tail::kLower, 1.0};
  // Risk of the cost (upper tail) that the limit bounds; risk.constraint. CVaR_0.1 by default.
  risk::RiskOptions constraint{risk::RiskKind::kCvar, risk::Tail::kUpper, 0.1};
  int window = 32;  // finished episodes in the Monte-Carlo constraint estimate; risk.window
  core::Status Validate() const;
};

// out(b) = rho(atoms.col(b)) for sorted atoms (N x B): distortion measures by their precomputed
// atom weights, the entropic one by a stable log-mean-exp. No allocation.
void RiskValues(const risk::RiskMeasure& rho, const std::vector<double>& weights,
                core::ConstMatrixRef<float> atoms,
                Eigen::Ref<core::RowVector<float>, 0, Eigen::InnerStride<>> out);

// The critic's chance-constraint prediction against Monte-Carlo evaluation episodes: the law of
// the episode cost predicted at the episodes' initial states is the mixture of Z_c(s_0) over
// them (equal weights), so P(C > d) is the mean exceedance of each state's atoms and CVaR is the
// upper-tail CVaR of the pooled atoms.
struct ChanceConstraintReport {
  double limit = 0, alpha = 0.1;
  double predicted_exceed = 0, predicted_cvar = 0, predicted_mean = 0;
  double mc_exceed = 0, mc_cvar = 0, mc_mean = 0;
  int episodes = 0, atoms = 0;
  std::string ToJson() const;  // one JSON object
};
core::Result<ChanceConstraintReport> CompareCostTail(const std::vector<std::vector<double>>& initial_atoms,
                                                     const std::vector<double>& episode_costs,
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

  // Minibatch step of every critic on rollout columns indices[0..batch): quantile Huber loss of
  // the atoms at obs against the target atoms (N x T*E each; targets[0] the reward's, targets[1 + k]
  // cost k's). Returns the summed losses.
  double FitMinibatch(const core::Matrix<float>& obs, const std::vector<core::Matrix<float>>& targets,
                      const int* indices, int batch, float max_grad_norm);

 private:
  DistributionalOptions options_;
  risk::QuantileCritic<float> critic_;
  core::Vector<float> reward_params_, grad_;
  std::vector<core::Vector<float>> cost_params_;
  core::Adam<float> reward_opt_;
  std::vector<core::Adam<float>> cost_opts_;
  risk::QuantileCriticWorkspace<float> ws_;
  core::Matrix<float> mb_obs_, mb_targets_, d_atoms_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_DISTRIBUTIONAL_H_
