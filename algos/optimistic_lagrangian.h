// Optimistic gradient ascent on the Lagrange multiplier of a cost constraint J_c <= d
// (`lagrange.method = optimistic`), the dual half of the optimistic ascent-descent of ReLOAD
// (Moskovitz, O'Donoghue, Veeriah, Flennerhag, Singh & Zahavy 2023, "ReLOAD: Reinforcement
// Learning with Optimistic Ascent-Descent for Last-Iterate Convergence in Constrained MDPs",
// ICML), i.e. optimistic gradient (Popov 1980; Daskalakis, Ilyas, Syrgkanis & Zeng 2018,
// "Training GANs with Optimism") on the dual:
//   lambda_{k+1} = min(lambda_max, max(0, lambda_k + lr (2 g_k - g_{k-1}))),  g_k = J_c,k - d,
// a plain ascent step plus the extrapolation lr (g_k - g_{k-1}), which damps the cycling of
// plain descent-ascent on a bilinear Lagrangian.
// Our choice: g_{-1} = g_0, so the first update is the plain step lr g_0, as if the point before
// the first were the first (x_{-1} = x_0, the usual start of optimistic methods); g_{-1} = 0
// would double the first step.
// Defaults: init 0.001 and lr 0.035 as the ascent's (OmniSafe's PPO-Lagrangian), plain steps.
#ifndef TAILSAFE_ALGOS_OPTIMISTIC_LAGRANGIAN_H_
#define TAILSAFE_ALGOS_OPTIMISTIC_LAGRANGIAN_H_

#include "core/status.h"

namespace tailsafe::algos {

struct OptimisticOptions {
  double init = 0.001;  // lagrange.init: lambda_0 (OmniSafe lagrangian_multiplier_init)
  // lagrange.lr: plain gradient steps on the violation in units of d (dual_update.h): 0.875 =
  // OmniSafe's lambda_lr 0.035 in raw cost units at d = 25.
  double lr = 0.875;
  double max = 100;  // lagrange.max: upper clip (PID's OmniSafe penalty_max)
  // Every field once: key (under lagrange. or pid.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("init", init, "lambda_0 (OmniSafe lagrangian_multiplier_init)");
    v("lr", lr, "step size per unit of d (OmniSafe lambda_lr x 25)");
    v("max", max, "upper clip (OmniSafe PID penalty_max)");
  }
  core::Status Validate() const;
};

class OptimisticLagrangian {
 public:
  explicit OptimisticLagrangian(const OptimisticOptions& options);
  double value() const { return lambda_; }
  // One optimistic step with the latest constraint estimate J_c against the limit d.
  void Update(double cost, double limit);
  void Set(double v) { lambda_ = v; }

  // The whole mutable state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(lambda_, previous_g_, started_);
  }

 private:
  OptimisticOptions options_;
  double lambda_;
  double previous_g_ = 0;  // g_{k-1}
  bool started_ = false;   // false until g_0 has been seen
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_OPTIMISTIC_LAGRANGIAN_H_
