#include "algos/dual_update.h"

#include <algorithm>
#include <cmath>

namespace tailsafe::algos {

core::Result<DualMethod> ParseDualMethod(const std::string& name) {
  if (name == "ascent") return DualMethod::kAscent;
  if (name == "pid") return DualMethod::kPid;
  if (name == "augmented") return DualMethod::kAugmented;
  if (name == "optimistic") return DualMethod::kOptimistic;
  if (name == "qp") return DualMethod::kQp;
  return core::InvalidArgument("lagrange.method: unknown method '" + name +
                               "' (known: ascent, pid, augmented, optimistic, qp)");
}

const char* DualMethodName(DualMethod method) {
  switch (method) {
    case DualMethod::kAscent:
      return "ascent";
    case DualMethod::kPid:
      return "pid";
    case DualMethod::kAugmented:
      return "augmented";
    case DualMethod::kOptimistic:
      return "optimistic";
    case DualMethod::kQp:
      return "qp";
  }
  return "unknown";
}

core::Status ViolationOptions::Validate() const {
  if (!(clip > 0) || !std::isfinite(clip))
    return core::InvalidArgument("lagrange.violation_clip must be finite and positive");
  return core::Status::Ok();
}

double ScaledViolation(double cost, double limit, const ViolationOptions& options) {
  if (!options.scale_free) return cost - limit;
  const double unit = limit > 0 ? limit : 1.0;
  return std::clamp((cost - limit) / unit, -options.clip, options.clip);
}

core::Status DualOptions::Validate() const {
  if (method != DualMethod::kQp)
    if (core::Status s = violation.Validate(); !s.ok()) return s;
  switch (method) {
    case DualMethod::kAscent:
      return ascent.Validate();
    case DualMethod::kPid:
      return pid.Validate();
    case DualMethod::kAugmented:
      return augmented.Validate();
    case DualMethod::kOptimistic:
      return optimistic.Validate();
    case DualMethod::kQp:
      return qp.Validate();
  }
  return core::InvalidArgument(
      "lagrange.method is not one of ascent, pid, augmented, optimistic, qp");
}

core::Status QpDualOptions::Validate() const {
  if (!(target_kl > 0) || !std::isfinite(target_kl))
    return core::InvalidArgument("lagrange.target_kl must be finite and positive");
  if (!(max > 0) || !std::isfinite(max))
    return core::InvalidArgument("lagrange.max must be finite and positive");
  return core::Status::Ok();
}

DualUpdate::Component DualUpdate::Make(const DualOptions& options) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  switch (options.method) {
    case DualMethod::kAscent:
      return LagrangeMultiplier(options.ascent);
    case DualMethod::kPid:
      return PidLagrangian(options.pid);
    case DualMethod::kAugmented:
      return AugmentedLagrangian(options.augmented);
    case DualMethod::kOptimistic:
      return OptimisticLagrangian(options.optimistic);
    case DualMethod::kQp:
      break;  // not a per-channel component (PpoLagrangian solves it)
  }
  TS_CHECK(false) << "lagrange.method qp has no per-channel component";
  return LagrangeMultiplier(options.ascent);
}

DualUpdate::DualUpdate(const DualOptions& options)
    : method_(options.method), violation_(options.violation), component_(Make(options)) {}

void DualUpdate::Update(double cost, double limit) {
  // Raw units: the component's own (J_c, d), as before the scale-free violation.
  if (!violation_.scale_free) {
    std::visit([&](auto& c) { c.Update(cost, limit); }, component_);
    return;
  }
  const double e = ScaledViolation(cost, limit, violation_);
  std::visit([&](auto& c) { c.Update(e, 0.0); }, component_);
}

double DualUpdate::value() const {
  return std::visit([](const auto& c) { return c.value(); }, component_);
}

void DualUpdate::Set(double v) {
  std::visit([&](auto& c) { c.Set(v); }, component_);
}

}  // namespace tailsafe::algos
