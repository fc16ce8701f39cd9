// Runtime monitor with emergency fallback. Wraps any shield; before and after it, checks
//  - the state: finite and inside the box where the task's analytic model is trusted
//    (TaskValidity below; outside it a model-based filter's guarantee is void),
//  - the action the shield returns: finite,
//  - the shield's own report: infeasible (only with shield.on_infeasible = fallback; by default
//    the shield's slack solution is applied and the step counted as infeasible),
// and on any of these hands the step to the task's fallback controller, which is recorded
// (ShieldOutcome::fallback, counted in ShieldStats). MakeShield uses the task's LQR where its
// safety description has an equilibrium (shields/lyapunov.h: cartpole-safe, point-circle) and
// TaskFallback elsewhere (safe-navigation: full braking; drone-landing: a = 0, the hover thrust).
#ifndef TAILSAFE_SHIELDS_MONITOR_H_
#define TAILSAFE_SHIELDS_MONITOR_H_

#include <functional>
#include <memory>

#include "shields/shield.h"

namespace tailsafe::shields {

// Where the task's model is trusted: |s_i| <= bound_i (inf: no bound); from the task's safety
// description (envs/env.h), unbounded without one.
struct ModelValidity {
  Eigen::VectorXd bound;
  bool Contains(const double* s) const;
};
ModelValidity TaskValidity(const envs::Env& env);

// action (act_dim) for the env's current state.
using FallbackFn = std::function<void(const envs::Env& env, core::VectorRef<float> action)>;
// The safety description's fallback a = clip(K s) (a = 0 without one), for the tasks without an
// LQR (above).
FallbackFn TaskFallback(const envs::Env& env);

class Monitor final : public Shield {
 public:
  Monitor(std::unique_ptr<Shield> inner, FallbackFn fallback, ModelValidity validity,
          bool fallback_on_infeasible, int state_dim);
  const char* name() const override { return inner_->name(); }
  void Reset(const envs::Env& env) override { inner_->Reset(env); }
  core::Status Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                      core::VectorRef<float> out, ShieldOutcome* outcome) override;

 private:
  std::unique_ptr<Shield> inner_;
  FallbackFn fallback_;
  ModelValidity validity_;
  bool fallback_on_infeasible_;
  Eigen::VectorXd s_;
};

}  // namespace tailsafe::shields

#endif  // TAILSAFE_SHIELDS_MONITOR_H_
