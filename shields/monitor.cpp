#include "shields/monitor.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "envs/cartpole.h"
#include "envs/point_circle.h"
#include "envs/safe_navigation.h"

namespace tailsafe::shields {

bool ModelValidity::Contains(const double* s) const {
  for (Eigen::Index i = 0; i < bound.size(); ++i)
    if (!std::isfinite(s[i]) || std::abs(s[i]) > bound(i)) return false;
  return true;
}

ModelValidity TaskValidity(const envs::Env& env) {
  ModelValidity v;
  const int n = env.model() ? env.model()->state_dim() : 0;
  v.bound = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  if (dynamic_cast<const envs::CartPoleSafe*>(&env)) {
    // Rigid-body model without track ends or stiction: trusted on the track, at moderate speeds.
    v.bound << 2.4, 10.0, std::numeric_limits<double>::infinity(), 30.0;
  } else if (dynamic_cast<const envs::PointCircle*>(&env)) {
    // Linear damping holds below a few times the terminal speed (2 m/s).
    v.bound << 10.0, 10.0, 6.0, 6.0;
  }
  return v;
}

FallbackFn BrakingFallback(const envs::Env& env) {
  if (dynamic_cast<const envs::SafeNavigation*>(&env)) {
    // Full braking of the double integrator: a = clip(-2 v / a_max).
    const double k = 2.0 / dynamic_cast<const envs::SafeNavigation&>(env).options().a_max;
    return [k](const envs::Env& e, core::VectorRef<float> a) {
      double s[4];
      e.GetState(s);
      a(0) = static_cast<float>(std::clamp(-k * s[2], -1.0, 1.0));
      a(1) = static_cast<float>(std::clamp(-k * s[3], -1.0, 1.0));
    };
  }
  // drone-landing: a = 0 is the hover thrust.
  return [](const envs::Env&, core::VectorRef<float> a) { a.setZero(); };
}

Monitor::Monitor(std::unique_ptr<Shield> inner, FallbackFn fallback, ModelValidity validity,
                 bool fallback_on_infeasible, int state_dim)
    : inner_(std::move(inner)),
      fallback_(std::move(fallback)),
      validity_(std::move(validity)),
      fallback_on_infeasible_(fallback_on_infeasible),
      s_(Eigen::VectorXd::Zero(std::max(1, state_dim))) {}

core::Status Monitor::Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                             core::VectorRef<float> out, ShieldOutcome* outcome) {
  bool anomaly = env.GetState(s_.data()) && !validity_.Contains(s_.data());
  if (!anomaly) {
    if (core::Status st = inner_->Filter(env, proposed, out, outcome); !st.ok()) return st;
    for (Eigen::Index i = 0; i < out.size(); ++i) anomaly = anomaly || !std::isfinite(out(i));
    anomaly = anomaly || (fallback_on_infeasible_ && outcome->infeasible);
  } else {
    *outcome = ShieldOutcome{};
  }
  if (!anomaly) return core::Status::Ok();
  fallback_(env, out);
  outcome->fallback = true;
  double d2 = 0;
  for (Eigen::Index i = 0; i < out.size(); ++i) {
    const double p = std::isfinite(proposed(i)) ? proposed(i) : 0.0;
    d2 += (out(i) - p) * (out(i) - p);
  }
  outcome->correction = std::sqrt(d2);
  outcome->intervened = true;
  return core::Status::Ok();
}

}  // namespace tailsafe::shields
