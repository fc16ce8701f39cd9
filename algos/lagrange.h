// Lagrange multipliers for cost constraints J_c <= d, as components an algorithm holds.
//
// LagrangeMultiplier: lambda >= 0 by projected gradient ascent on the Lagrangian's dual,
//   lambda <- max(0, lambda + step(J_c - d)),
// where step is plain gradient ascent (lr (J_c - d)) or Adam on the loss -lambda (J_c - d)
// followed by the projection (OmniSafe's PPO-Lagrangian default: Adam, lr 0.035, init 0.001).
//
// PidLagrangian (Stooke, Achiam & Abbeel 2020, Algorithm 2, "PID Lagrangian"), per update with
// the latest cost estimate J_c:
//   delta   = J_c - d
//   I       = max(0, I + Ki delta)                      integral with anti-windup at 0
//   delta_p = a_p delta_p + (1 - a_p) delta              EMA-smoothed proportional error
//   c_d     = a_d c_d + (1 - a_d) J_c                    EMA-smoothed cost for the derivative
//   D       = max(0, c_d - c_d[k - delay])               derivative over `delay` updates
//   lambda  = min(lambda_max, max(0, Kp delta_p + I + Kd D))
// Defaults: Kp 0.1, Ki 0.01, Kd 0.01, EMA 0.95, delay 10, lambda_max 100 (the common defaults of
// ../shared/reference/KNOWN_ANSWERS.md).
#ifndef TAILSAFE_ALGOS_LAGRANGE_H_
#define TAILSAFE_ALGOS_LAGRANGE_H_

#include <deque>
#include <string>

#include "core/status.h"

namespace tailsafe::algos {

struct LagrangeOptions {
  double init = 0.001;         // OmniSafe lagrangian_multiplier_init
  double lr = 0.035;           // OmniSafe lambda_lr
  bool adam = true;            // OmniSafe lambda_optimizer: Adam; false: plain gradient ascent
  double max = 1e6;            // upper clip (no clip in the plain method)
  core::Status Validate() const;
};

class LagrangeMultiplier {
 public:
  explicit LagrangeMultiplier(const LagrangeOptions& options);
  double value() const { return lambda_; }
  // One ascent step with the latest constraint estimate J_c against the limit d.
  void Update(double cost, double limit);
  void Set(double v) { lambda_ = v; }

 private:
  LagrangeOptions options_;
  double lambda_;
  double m_ = 0, v_ = 0;  // Adam moments
  long t_ = 0;
};

struct PidOptions {
  double kp = 0.1, ki = 0.01, kd = 0.01;  // Stooke et al. 2020 / KNOWN_ANSWERS.md defaults
  double ema_p = 0.95, ema_d = 0.95;      // EMA factors of the P and D terms
  int delay = 10;                         // derivative delay in updates
  double max = 100.0;                     // lambda cap
  core::Status Validate() const;
};

class PidLagrangian {
 public:
  explicit PidLagrangian(const PidOptions& options);
  double value() const { return lambda_; }
  void Update(double cost, double limit);
  double integral() const { return integral_; }

 private:
  PidOptions options_;
  double lambda_ = 0, integral_ = 0, delta_p_ = 0, cost_d_ = 0;
  std::deque<double> history_;  // past smoothed costs, oldest first
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_LAGRANGE_H_
