// Inverse RL of a cost (report eq. 27) on a tabular CMDP with a known reward: maximum causal
// entropy IRL (Ziebart et al. 2008, 2010) with the cost linear in state features, c_w(s) =
// w . phi(s). The demonstrator is modelled as the soft-optimal policy of r - c_w over the
// horizon T (finite-horizon soft value iteration: Q_t = r - c_w + P V_{t+1},
// V_t(s) = log sum_a exp Q_t(s, a), pi_t(a|s) = exp(Q_t - V_t)), and w minimises the convex
// dual of the feature-matching problem (Ziebart 2010, ch. 5; Bloem & Bambos 2014):
//   g(w) = E_{s0 ~ p0}[V_0^w(s0)] - (R_D - w . mu_D),   grad g = mu_D - mu_w,
// with R_D and mu_D the demonstrations' mean reward sum and feature counts sum_t phi(s_t),
// mu_w the soft policy's expected counts. At the minimum the policy matches the demonstrations'
// feature counts; with demonstrations drawn from the soft policy of w* the minimum is w*
// (unique when the features' counts are affinely independent over policies). Solved with Ceres'
// line-search L-BFGS (ceres::GradientProblem). Weights are not sign-constrained (a negative
// weight is a learned preference).
#ifndef TAILSAFE_ALGOS_IRL_H_
#define TAILSAFE_ALGOS_IRL_H_

#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace tailsafe::algos {

struct TabularCmdp {
  int num_states = 0, num_actions = 0, horizon = 0;
  std::vector<double> transition;  // P(s' | s, a) at ((s A + a) S + s')
  std::vector<double> reward;      // r(s, a) at (s A + a)
  Eigen::MatrixXd features;        // (S x K) phi(s)
  std::vector<double> initial;     // p0(s)
  core::Status Validate() const;   // sizes, distributions
};

// pi_t(a|s) at ((t S + s) A + a) for t < horizon, the soft-optimal policy of r - w . phi.
std::vector<double> SoftPolicy(const TabularCmdp& m, const Eigen::VectorXd& w,
                               double* log_partition = nullptr);
// sum_t E[phi(s_t)] and sum_t E[r(s_t, a_t)] under a time-varying policy from p0.
Eigen::VectorXd FeatureCounts(const TabularCmdp& m, const std::vector<double>& policy,
                              double* reward_sum = nullptr);

struct DemoStatistics {
  double reward_sum = 0;     // R_D, per trajectory
  Eigen::VectorXd features;  // mu_D, per trajectory
};
// From trajectories of states and actions (each `horizon` long).
DemoStatistics DemoStatisticsOf(const TabularCmdp& m, const std::vector<std::vector<int>>& states,
                                const std::vector<std::vector<int>>& actions);

struct IrlResult {
  Eigen::VectorXd w;
  double dual = 0;           // g(w)
  double gradient_norm = 0;  // |mu_D - mu_w|
  int iterations = 0;
};
// Minimises g from w0 (empty: zeros); kInvalidArgument for a bad CMDP or statistics.
core::Result<IrlResult> MaxEntCostIrl(const TabularCmdp& m, const DemoStatistics& demos,
                                      Eigen::VectorXd w0 = {}, int max_iterations = 500);

// Continuous tasks: the same model over whole trajectories, estimated from samples (relative
// entropy IRL, Boularias, Kober & Peters 2011, AISTATS, with the known reward in the tilt). Given
// N sample trajectories tau_j with reward sums R_j and feature sums Phi_j = sum_t phi(o_t), the
// demonstrator's law is the exponential tilt of the samples' empirical law q,
//   p_w(tau_j) = exp(R_j - w . Phi_j) / sum_i exp(R_i - w . Phi_i),
// the maximum-entropy law relative to q that matches the demonstrations' feature counts (with
// q the law of the sampling policies the importance weights of Boularias et al. are 1). w
// minimises the convex dual
//   g(w) = log sum_j exp(R_j - w . Phi_j) - (R_D - w . Phi_D) + (l2 / 2) |w|^2,
//   grad g = Phi_D - E_{p_w}[Phi] + l2 w,
// R_D, Phi_D the demonstrations' means. The samples should include the demonstrations (as the
// background samples of Finn et al. 2016) so that Phi_D lies in their hull and g is bounded.
struct TrajectorySamples {
  Eigen::MatrixXd features;  // (K x N) Phi_j
  Eigen::VectorXd rewards;   // (N) R_j
};

// Minimises g by Ceres' L-BFGS from w = 0; kInvalidArgument for mismatched sizes or values that
// are not finite or l2 < 0.
core::Result<IrlResult> RelativeEntropyCostIrl(const TrajectorySamples& samples,
                                               const DemoStatistics& demos, double l2 = 0,
                                               int max_iterations = 500);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_IRL_H_
