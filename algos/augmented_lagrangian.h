// Augmented Lagrangian (method of multipliers) for the inequality constraint g = J_c - d <= 0
// (`lagrange.method = augmented`), as APPO uses it (Dai, Ji, Yang, Zheng & Pan 2023,
// "Augmented Proximal Policy Optimization for Safe Reinforcement Learning", AAAI). The policy
// maximises J_r - P(g; lambda, mu) with the quadratic penalty of the inequality form
// (Bertsekas 1982, "Constrained Optimization and Lagrange Multiplier Methods", ch. 3;
// Nocedal & Wright 2006, eq. 17.65, written there for c = -g >= 0 with their mu = 1 / ours):
//   P(g; lambda, mu) = lambda g + (mu / 2) g^2    if lambda + mu g >= 0,
//                    = -lambda^2 / (2 mu)         otherwise,
// so dP/dg = max(0, lambda + mu g): the policy gradient of the penalty is that factor times
// grad J_c, and the surrogate weighs the cost advantage by
//   lambda_eff = max(0, lambda + mu g)                                   (the weight, value())
// at the fresh g. The multiplier takes the method-of-multipliers step, whose step size is the
// penalty itself (Bertsekas 1982; Nocedal & Wright's update after eq. 17.65):
//   lambda <- max(0, lambda + mu g).
// Order per Update with the fresh estimate g: the multiplier step first, then the weight from
// the stepped multiplier and the same g, as in APPO's code release (the multiplier is updated
// with the epoch's J_c, then the factor max(0, lambda + sigma (J_c - d)) weighs the cost
// surrogate). Both are clipped to lambda_max.
// Our choices against that release: its multiplier step is Adam on the plain Lagrangian (lr 0.2)
// and sigma may grow by a factor 1 + rho; here the step is mu g and mu stays fixed, so one
// number sets both, as in the textbook method.
// With a weight fixed for the whole policy update, the pair (lambda, lambda_eff) is the PI
// controller I = max(0, I + mu g), output max(0, I + mu g): algos/pid_lagrangian.h with
// Kp = Ki = mu, Kd = 0, a_p = 0. The penalty's curvature mu enters the policy only through
// lambda_eff's dependence on the fresh g; a surrogate that re-estimates g within its update can
// use AugmentedPenaltySlope directly.
// Defaults: init 0.001 as APPO's code release (multiplier_init); its sigma 0.1 is in raw cost
// units, here g is in units of d (algos/dual_update.h), so mu = 2.5 is the same step at d = 25;
// cap 100.
#ifndef TAILSAFE_ALGOS_AUGMENTED_LAGRANGIAN_H_
#define TAILSAFE_ALGOS_AUGMENTED_LAGRANGIAN_H_

#include "core/status.h"

namespace tailsafe::algos {

// P(g; lambda, mu) above (Nocedal & Wright eq. 17.65 with c = -g and their mu = 1 / mu).
double AugmentedPenalty(double g, double lambda, double mu);
// dP/dg = max(0, lambda + mu g): the weight on grad g.
double AugmentedPenaltySlope(double g, double lambda, double mu);

struct AugmentedOptions {
  double init = 0.001;  // lagrange.init: lambda_0, also the weight before any update (APPO)
  // lagrange.penalty: mu > 0, curvature and multiplier step (APPO sigma); 2.5 = 0.1 in raw cost
  // units at d = 25, the violation being in units of d (dual_update.h).
  double penalty = 2.5;
  double max = 100;  // lagrange.max: cap on multiplier and weight (PID's OmniSafe penalty_max)
  // Every field once: key (under lagrange. or pid.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("init", init, "lambda_0, also the weight before any update (APPO)");
    v("penalty", penalty, "mu > 0: curvature and step per unit of d (APPO sigma)");
    v("max", max, "cap on multiplier and weight (OmniSafe PID penalty_max)");
  }
  core::Status Validate() const;
};

class AugmentedLagrangian {
 public:
  explicit AugmentedLagrangian(const AugmentedOptions& options);
  // lambda_eff, the weight the policy surrogate uses on the cost advantage now.
  double value() const { return weight_; }
  // The multiplier lambda of the augmented Lagrangian.
  double multiplier() const { return lambda_; }
  // Multiplier step with g = J_c - d, then the weight at the same g.
  void Update(double cost, double limit);
  // Sets multiplier and weight to v (a weight at g = 0), for tests and benchmarks.
  void Set(double v) { lambda_ = weight_ = v; }

  // The whole mutable state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(lambda_, weight_);
  }

 private:
  AugmentedOptions options_;
  double lambda_, weight_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_AUGMENTED_LAGRANGIAN_H_
