// The Lagrange-multiplier update of one cost constraint J_c <= d as a component chosen by
// `lagrange.method`:
//   ascent      projected gradient ascent, plain or Adam (algos/lagrange.h)
//   pid         PID Lagrangian, Stooke et al. 2020 (algos/pid_lagrangian.h)
//   augmented   method of multipliers, quadratic penalty, APPO (algos/augmented_lagrangian.h)
//   optimistic  optimistic gradient ascent, ReLOAD (algos/optimistic_lagrangian.h)
//   qp          on-policy learners only, every cost channel at once: the multipliers of the
//               epoch's linearised trust-region problem, the dual of CPO's step (Achiam et al.
//               2017, eq. 10) solved by NLopt or Ceres (algos/dual_qp.h); recomputed each epoch
//               from the fresh estimates, so they couple the channels through their gradients
//               (ppo_lagrangian.h). Not a DualUpdate component.
// Each takes one Update per fresh estimate of J_c and reports value(), the weight the policy
// surrogate puts on the cost advantage now. Order matters: update with the estimate of the
// current policy before the policy step that uses the multiplier (as OmniSafe and APPO order an
// epoch). On the bilinear toy of tests/unit/algos/dual_update_test.cpp the optimistic and
// augmented updates then settle in the last iterate where plain ascent cycles; with the
// multiplier one estimate behind (sac.cpp's per-step order) they cycle too, and only PID, whose
// default Kp is ten times Ki, settles.
//
// Config keys and the options they fill (only the selected method's keys are read, so a key of
// another method is an unread-key error rather than silently ignored):
//   ascent      lagrange.init, lagrange.lr, lagrange.adam, lagrange.max
//   pid         pid.kp, pid.ki, pid.kd, pid.ema_p, pid.ema_d, pid.delay, pid.max
//   augmented   lagrange.init, lagrange.penalty, lagrange.max
//   optimistic  lagrange.init, lagrange.lr, lagrange.max
//   qp          lagrange.solver, lagrange.target_kl, lagrange.max
// lagrange.init, lagrange.lr and lagrange.max keep one meaning across the methods that have
// them; the PID controller starts from its state (I = 0) and has its own cap pid.max.
#ifndef TAILSAFE_ALGOS_DUAL_UPDATE_H_
#define TAILSAFE_ALGOS_DUAL_UPDATE_H_

#include <string>
#include <variant>

#include "algos/augmented_lagrangian.h"
#include "algos/dual_qp.h"
#include "algos/lagrange.h"
#include "algos/optimistic_lagrangian.h"
#include "algos/pid_lagrangian.h"
#include "core/status.h"

namespace tailsafe::algos {

enum class DualMethod { kAscent, kPid, kAugmented, kOptimistic, kQp };

// lagrange.method = qp: the linearised problem's trust region and the back end of its dual.
struct QpDualOptions {
  DualBackend solver = DualBackend::kNlopt;
  double target_kl = 0.01;  // delta_KL of the linearised step (CPO's default)
  double max = 100;         // cap on each multiplier (and its value in recovery)
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("solver", solver, "back end of the dual: nlopt (MMA) or ceres (NNLS)");
    v("target_kl", target_kl, "delta_KL of the linearised trust-region step (CPO: 0.01)");
    v("max", max, "cap on each multiplier, and its value while the channel is infeasible");
  }
  core::Status Validate() const;
};

// "ascent", "pid", "augmented", "optimistic", "qp"; anything else is an error naming
// lagrange.method.
core::Result<DualMethod> ParseDualMethod(const std::string& name);
const char* DualMethodName(DualMethod method);

// How every per-channel component sees the constraint (not qp): the violation in units of the
// limit, clipped,
//   e = clip((J_c - d) / u, -clip, clip),  u = d (or 1 for d = 0),
// passed to the component as its error (J_c - d -> e). One rate then means the same on any task
// and limit, and an early estimate far over the limit (CVaR estimates 10-20 d in the first
// epochs of point-circle) moves the multiplier no faster than a violation of clip d, so it can be
// unwound as fast as it was wound (with raw units and the augmented update's mu = 0.1 it rose by
// up to 50-77 in one epoch and fell by at most mu d = 2.5 per epoch). OmniSafe's Lagrange and
// PID updates (and Stooke et al. 2020) take the raw J_c - d; the PID paper's gains were tuned for
// its tasks' cost units. The defaults of each component's rates are the raw-unit defaults times
// 25 (Safety-Gymnasium's limit, at which they were chosen), so at d = 25 an unclipped step is
// unchanged; Adam's step is scale-free already and keeps its lr.
struct ViolationOptions {
  bool scale_free = true;  // lagrange.scale_free: e in units of d (false: the raw J_c - d)
  double clip = 1.0;       // lagrange.violation_clip: |e| <= clip (with scale_free)
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("scale_free", scale_free, "violation (J_c - d) / d in units of the limit, clipped");
    v("violation_clip", clip, "clip of the scale-free violation, in units of d");
  }
  core::Status Validate() const;
};

// e above: (cost - limit) / u clipped to [-clip, clip] (scale_free), else cost - limit.
double ScaledViolation(double cost, double limit, const ViolationOptions& options);

struct DualOptions {
  DualMethod method = DualMethod::kAscent;  // lagrange.method
  ViolationOptions violation;               // lagrange.scale_free, lagrange.violation_clip
  LagrangeOptions ascent;        // lagrange.init, lagrange.lr, lagrange.adam, lagrange.max
  PidOptions pid;                // pid.*
  AugmentedOptions augmented;    // lagrange.init, lagrange.penalty, lagrange.max
  OptimisticOptions optimistic;  // lagrange.init, lagrange.lr, lagrange.max
  QpDualOptions qp;              // lagrange.solver, lagrange.target_kl, lagrange.max
  // Validates the selected method's options (the others are not used).
  core::Status Validate() const;
};

// One constraint's multiplier: holds exactly one of the four components.
class DualUpdate {
 public:
  explicit DualUpdate(const DualOptions& options);
  // One update with the fresh estimate J_c against the limit d: the component's step on the
  // error ScaledViolation(J_c, d). Does not allocate.
  void Update(double cost, double limit);
  // The multiplier the policy surrogate uses now.
  double value() const;
  // Overrides the multiplier (tests and benchmarks); see each component's Set.
  void Set(double v);
  DualMethod method() const { return method_; }
  // The selected component's state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    std::visit([&a](auto& c) { c.State(a); }, component_);
  }

 private:
  using Component =
      std::variant<LagrangeMultiplier, PidLagrangian, AugmentedLagrangian, OptimisticLagrangian>;
  static Component Make(const DualOptions& options);

  DualMethod method_;
  ViolationOptions violation_;
  Component component_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_DUAL_UPDATE_H_
