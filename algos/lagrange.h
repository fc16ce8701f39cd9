// Projected gradient ascent on the Lagrange multiplier of a cost constraint J_c <= d
// (`lagrange.method = ascent`), the dual update of PPO-Lagrangian (Ray, Achiam & Amodei 2019,
// "Benchmarking Safe Exploration in Deep Reinforcement Learning"; OmniSafe's Lagrange):
//   lambda <- min(lambda_max, max(0, lambda + step(J_c - d))),
// where step is plain gradient ascent, lr (J_c - d), or one Adam step (Kingma & Ba 2015,
// Algorithm 1) on the loss -lambda (J_c - d). Defaults: OmniSafe's PPO-Lagrangian (Adam, lr
// 0.035, init 0.001).
#ifndef TAILSAFE_ALGOS_LAGRANGE_H_
#define TAILSAFE_ALGOS_LAGRANGE_H_

#include <string>

#include "core/status.h"

namespace tailsafe::algos {

struct LagrangeOptions {
  double init = 0.001;  // lagrange.init: lambda_0 (OmniSafe lagrangian_multiplier_init)
  double lr = 0.035;    // lagrange.lr: step size (OmniSafe lambda_lr)
  bool adam = true;     // lagrange.adam: Adam (OmniSafe lambda_optimizer); false: plain ascent
  double max = 100;     // lagrange.max: upper clip (PID's OmniSafe penalty_max; OmniSafe: none)
  // Every field once: key (under lagrange. or pid.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("init", init, "lambda_0 (OmniSafe lagrangian_multiplier_init)");
    v("lr", lr, "step size (OmniSafe lambda_lr)");
    v("adam", adam, "Adam (OmniSafe lambda_optimizer); false: plain ascent");
    v("max", max, "upper clip (OmniSafe PID penalty_max)");
  }
  core::Status Validate() const;
};

class LagrangeMultiplier {
 public:
  explicit LagrangeMultiplier(const LagrangeOptions& options);
  double value() const { return lambda_; }
  // One ascent step with the latest constraint estimate J_c against the limit d.
  void Update(double cost, double limit);
  void Set(double v) { lambda_ = v; }

  // The whole mutable state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(lambda_, m_, v_, t_);
  }

 private:
  LagrangeOptions options_;
  double lambda_;
  double m_ = 0, v_ = 0;  // Adam moments
  long t_ = 0;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_LAGRANGE_H_
