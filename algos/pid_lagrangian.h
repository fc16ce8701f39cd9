// PID Lagrangian (`lagrange.method = pid`): the multiplier of a cost constraint J_c <= d as the
// output of a PID controller on the violation (Stooke, Achiam & Abbeel 2020, "Responsive Safety
// in Reinforcement Learning by PID Lagrangian Methods", ICML, Algorithm 2), with the
// EMA-smoothed proportional error and the delayed derivative of the authors' code release
// (rlpyt, cppo_pid.py), which OmniSafe's PIDLagrangian repeats. Per update with the latest cost
// estimate J_c:
//   delta   = J_c - d
//   I       = max(0, I + Ki delta)                    integral, anti-windup at 0
//   delta_p = a_p delta_p + (1 - a_p) delta            smoothed proportional error
//   c_d     = a_d c_d + (1 - a_d) J_c                  smoothed cost
//   D       = max(0, c_d - cost_ds[0])                 derivative over `delay` updates
//   lambda  = min(lambda_max, max(0, Kp delta_p + I + Kd D))
//   cost_ds.append(c_d)
// cost_ds holds at most `delay` smoothed costs, oldest first, and starts as [0] (the release's
// deque([0], maxlen=delay)). So update k = 1, 2, ... differences against c_d of update
// max(0, k - delay), where "update 0" stands for the initial 0: for the first `delay` updates
// D = c_d itself, the rise of the smoothed cost from 0.
// Defaults: the gains of the code release as OmniSafe's CPPOPID configuration sets them
// (Kp 0.1, Ki 0.01, Kd 0.01, d_delay 10, both EMA factors 0.95, penalty_max 100).
#ifndef TAILSAFE_ALGOS_PID_LAGRANGIAN_H_
#define TAILSAFE_ALGOS_PID_LAGRANGIAN_H_

#include <cstdint>
#include <vector>

#include "core/status.h"

namespace tailsafe::algos {

struct PidOptions {
  // Gains on the violation in units of d (dual_update.h): OmniSafe CPPOPID's raw-unit gains
  // (0.1, 0.01, 0.01) times 25, the same steps at d = 25.
  double kp = 2.5;      // pid.kp: proportional gain Kp
  double ki = 0.25;     // pid.ki: integral gain Ki
  double kd = 0.25;     // pid.kd: derivative gain Kd
  double ema_p = 0.95;  // pid.ema_p: EMA factor a_p of the proportional error, in [0, 1)
  double ema_d = 0.95;  // pid.ema_d: EMA factor a_d of the cost the derivative uses, in [0, 1)
  int delay = 10;       // pid.delay: derivative delay in updates, >= 1 (OmniSafe d_delay)
  double max = 100.0;   // pid.max: cap lambda_max on the output (OmniSafe penalty_max)
  // Every field once: key (under lagrange. or pid.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("kp", kp, "proportional gain Kp, per unit of d (OmniSafe CPPOPID x 25)");
    v("ki", ki, "integral gain Ki, per unit of d (OmniSafe CPPOPID x 25)");
    v("kd", kd, "derivative gain Kd, per unit of d (OmniSafe CPPOPID x 25)");
    v("ema_p", ema_p, "EMA factor a_p of the proportional error, in [0, 1)");
    v("ema_d", ema_d, "EMA factor a_d of the cost the derivative uses, in [0, 1)");
    v("delay", delay, "derivative delay in updates, >= 1 (OmniSafe d_delay)");
    v("max", max, "cap lambda_max on the output (OmniSafe penalty_max)");
  }
  core::Status Validate() const;
};

class PidLagrangian {
 public:
  explicit PidLagrangian(const PidOptions& options);
  // The multiplier the policy surrogate uses: 0 before the first update.
  double value() const { return lambda_; }
  // One controller step with the latest constraint estimate J_c against the limit d.
  // Does not allocate.
  void Update(double cost, double limit);
  // Overrides the output until the next Update recomputes it from the controller state
  // (tests and benchmarks that need a given multiplier).
  void Set(double v) { lambda_ = v; }
  double integral() const { return integral_; }

  // The whole mutable state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(lambda_, integral_, delta_p_, cost_d_, cost_ds_, updates_);
  }

 private:
  PidOptions options_;
  double lambda_ = 0, integral_ = 0, delta_p_ = 0, cost_d_ = 0;
  // cost_ds as a ring: smoothed cost of update j at [j % delay], update 0's entry = 0.
  std::vector<double> cost_ds_;  // (delay)
  std::int64_t updates_ = 0;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_PID_LAGRANGIAN_H_
