// Constrained Policy Optimization (Achiam, Held, Tamar & Abbeel 2017).
//
// The step solves the local problem in the "minimise" form of the paper's appendix: with g the
// gradient of the objective to minimise (the negated reward surrogate), b_k the gradients of the
// cost surrogates, c_k = J_ck - d_k and H the Fisher matrix,
//   minimise g^T x  subject to  b_k^T x + c_k <= 0,  (1/2) x^T H x <= delta_KL.
// So delta = 2 delta_KL in the closed form below (the factor that is easy to lose between the two
// forms), and with q = g^T H^-1 g, r = g^T H^-1 b, s = b^T H^-1 b the single-constraint dual has
// the closed form of the appendix (f_a, f_b, lambda_a, lambda_b clipped into their regions, nu =
// max(0, (lambda c - r) / s), x* = -(1/lambda) H^-1 (g + nu b)); when c > 0 and c^2 / s > delta no
// step is feasible and the recovery step x = -sqrt(delta / s) H^-1 b decreases the cost. Several
// constraints: the dual max_{lambda, nu >= 0} -(q + 2 nu^T r + nu^T S nu) / (2 lambda) + nu^T c
// - lambda delta / 2 is solved with NLopt (bounded) or Ceres (cpo.dual_solver, algos/dual_qp.h),
// and the primal step is re-checked against every constraint and the trust region afterwards
// (NLopt 2.7.1 can report success at an infeasible point).
//
// The trainer (Cpo, at the end) is the on-policy machinery (on_policy.h) with this step in place
// of PPO's minibatch epochs, then update_epochs of critic regression.
//
// Scaling of c: per step. J_c and d are per-episode costs; c = (J_c - d) / L with L the mean
// episode length, matching b = grad mean_t(rho_t A_c,t), the per-step cost surrogate.
#ifndef TAILSAFE_ALGOS_CPO_H_
#define TAILSAFE_ALGOS_CPO_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "algos/dual_qp.h"
#include "algos/on_policy.h"
#include "core/policy.h"
#include "core/rollout.h"
#include "core/status.h"
#include "core/types.h"

namespace tailsafe::algos {

enum class CpoCase {
  kTrustRegion,   // the constraint is inactive: the plain trust-region step (nu = 0)
  kConstrained,   // the constraint shapes the step (nu >= 0 from the dual)
  kRecovery,      // infeasible: step that only decreases the cost
  kNoConstraint,  // s ~ 0: the cost gradient gives no direction, trust-region step
};

struct CpoDual {
  CpoCase kind = CpoCase::kTrustRegion;
  double lambda = 0, nu = 0;
};

// The single-constraint closed form (minimise form; delta is the bound on x^T H x).
CpoDual SolveCpoDual(double q, double r, double s, double c, double delta);

// x* from the dual: -(1/lambda)(h_inv_g + nu h_inv_b), or the recovery step -sqrt(delta/s) h_inv_b.
core::Vector<double> CpoStep(const CpoDual& d, const core::Vector<double>& h_inv_g,
                             const core::Vector<double>& h_inv_b, double s, double delta);

struct CpoMultiDual {
  bool feasible = true;  // false: recovery along the violated constraints
  double lambda = 0;
  core::Vector<double> nu;
  double dual_value = 0;
};

// The K-constraint dual by NLopt (LD_MMA on lambda >= 1e-8, nu >= 0), given q, r_k = g^T H^-1 b_k,
// S = B^T H^-1 B and c. A constraint with c_k > 0 and c_k^2 / s_kk > delta is infeasible on its
// own (feasible = false: recover); joint infeasibility of constraints that are each feasible shows
// up as a primal step violating them, which the caller re-checks after every solve.
core::Result<CpoMultiDual> SolveCpoDualNlopt(double q, const core::Vector<double>& r,
                                             const core::Matrix<double>& S,
                                             const core::Vector<double>& c, double delta);

// ---------------------------------------------------------------------------------------------
// The policy update (Achiam et al. 2017, Algorithm 1, as in their reference implementation).

// Defaults: delta_KL 0.01 and backtracking 0.8 x 15 (Achiam et al. 2017 / OmniSafe's CPO);
// CG 15 iterations with damping 0.1 (OmniSafe cg_iters, cg_damping).
struct CpoOptions {
  double target_kl = 0.01;  // delta_KL of the trust region (1/2) x^T H x <= delta_KL
  double cg_damping = 0.1;  // H + damping I in the conjugate-gradient solves
  int cg_iters = 15;
  double backtrack = 0.8;  // step scale per line-search iteration
  int line_search_steps = 15;
  // Back end of the dual with two or more cost channels (algos/dual_qp.h).
  DualBackend dual_solver = DualBackend::kNlopt;
  // Every field once: key (under cpo.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("target_kl", target_kl, "delta_KL of the trust region (1/2) x^T H x <= delta_KL");
    v("cg_damping", cg_damping, "H + damping I in the conjugate-gradient solves");
    v("cg_iters", cg_iters, "conjugate-gradient iterations");
    v("backtrack", backtrack, "step scale per line-search iteration");
    v("line_search_steps", line_search_steps, "backtracking steps before the update is rejected");
    v("dual_solver", dual_solver, "dual of two or more constraints: nlopt (MMA) or ceres (NNLS)");
  }
  core::Status Validate() const;
};

struct CpoStepStats {
  CpoCase kind = CpoCase::kTrustRegion;
  int accepted = -1;  // line-search iteration taken, -1: no step accepted (kept theta)
  double kl = 0;      // mean KL of the accepted step
  double reward_improvement = 0, cost_change = 0;  // surrogate changes of the accepted step
  double lambda = 0, nu = 0;
};

// The inputs of the dual at the current policy: q = g^T H^-1 g, r_k = g^T H^-1 b_k,
// S_kl = b_k^T H^-1 b_l, and the spread of each channel's cost advantages over the rollout.
struct CpoDualInputs {
  double q = 0;
  core::Vector<double> r;
  core::Matrix<double> S;
  core::Vector<double> cost_adv_std;
};

// One CPO policy step on the whole rollout (its reward and cost advantages filled by GAE):
// g and b_k from the surrogates, H^-1 g and H^-1 b_k by CG on analytic Fisher-vector products,
// the dual (closed form for one constraint, NLopt or Ceres for several: cpo.dual_solver), then
// a backtracking line search that accepts only steps within the KL bound that change each cost
// surrogate by at most max(-c, 0) and, while every constraint holds (all c <= 0), improve the
// reward surrogate; in recovery, only steps that decrease the cost surrogate. c_per_step:
// (J_c,k - d) / mean episode length, per channel.
class CpoUpdater {
 public:
  CpoUpdater(const core::Policy<float>& policy, int batch, int num_costs,
             const CpoOptions& options);
  CpoStepStats Step(core::Vector<float>& params, const core::RolloutBuffer& rollout,
                    const core::Vector<double>& c_per_step);
  // The first half of Step: g, b_k, the CG solves and the dual's inputs at params (reward
  // advantages standardised, cost advantages centred over the rollout).
  CpoDualInputs Linearise(const core::Vector<float>& params, const core::RolloutBuffer& rollout);

 private:
  // Surrogates mean(rho A_r) and mean(rho A_c,k) and the mean KL at params.
  void Evaluate(const core::Vector<float>& params, const core::RolloutBuffer& rollout,
                double* reward, core::Vector<double>* cost, double* kl);
  const core::Policy<float>& pi_;
  CpoOptions options_;
  core::PolicyWorkspace<float> ws_;
  core::RowVector<float> adv_r_, weights_, logp_, kl_;
  core::Matrix<float> adv_c_;
  core::Vector<float> grad_, g_, x_, r_, p_, hp_, fvp_, theta_old_;
  std::vector<core::Vector<float>> b_, h_inv_b_;
  core::Vector<float> h_inv_g_;
};

// cpo: per epoch one CpoUpdater step on the whole rollout with c_k = (J_c,k - d) / L (L the
// window's mean true episode length), then update_epochs passes of critic regression on shuffled
// minibatches.
class Cpo final : public OnPolicyTrainer {
 public:
  Cpo(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
      const CpoOptions& cpo, std::uint64_t seed);

 protected:
  UpdateStats Update(const core::Vector<double>& estimate) override;
  bool ppo_actor_steps() const override { return false; }

 private:
  CpoUpdater updater_;
  std::vector<int> critic_indices_;    // every epoch's shuffled minibatch columns, in order
  std::vector<double> critic_losses_;  // the reward critic's loss per minibatch
  double policy_step_seconds_ = 0;     // of the last policy step (FitCriticsAlongside's head)
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_CPO_H_
