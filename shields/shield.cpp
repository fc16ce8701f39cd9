#include "shields/shield.h"

#include <algorithm>
#include <cmath>

#include "core/logger.h"
#include "shields/cbf.h"
#include "shields/learned_safety_layer.h"
#include "shields/lyapunov.h"
#include "shields/monitor.h"

namespace tailsafe::shields {

void ShieldStats::Add(const ShieldOutcome& o, double latency_us) {
  ++steps_;
  interventions_ += o.intervened;
  infeasible_ += o.infeasible;
  fallbacks_ += o.fallback;
  if (o.intervened) correction_sum_ += o.correction;
  if (latencies_.size() < kMaxLatencies) {
    if (latencies_.capacity() == latencies_.size())
      latencies_.reserve(std::max<std::size_t>(4096, 2 * latencies_.size()));
    latencies_.push_back(static_cast<float>(latency_us));
  }
}

void ShieldStats::Merge(const ShieldStats& o) {
  steps_ += o.steps_;
  interventions_ += o.interventions_;
  infeasible_ += o.infeasible_;
  fallbacks_ += o.fallbacks_;
  correction_sum_ += o.correction_sum_;
  for (float l : o.latencies_)
    if (latencies_.size() < kMaxLatencies) latencies_.push_back(l);
}

double ShieldStats::LatencyQuantile(double q) const {
  if (latencies_.empty()) return 0;
  std::vector<float> v = latencies_;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

core::Status ShieldOptions::Validate() const {
  if (!(k1 > 0) || !(k2 > 0)) return core::InvalidArgument("shield.k1 and shield.k2 must be > 0");
  if (!(margin >= 0)) return core::InvalidArgument("shield.margin must be >= 0");
  if (!(slack_penalty > 0)) return core::InvalidArgument("shield.slack_penalty must be > 0");
  if (!(lyapunov_rate >= 0)) return core::InvalidArgument("shield.lyapunov_rate must be >= 0");
  if (exploration_steps < 100)
    return core::InvalidArgument("shield.exploration_steps must be >= 100");
  return core::Status::Ok();
}

std::vector<std::pair<std::string, std::string>> ShieldNames() {
  return {
      {"cbf",
       "control barrier function filter on the task's analytic model (high-order CBF, exact QP)"},
      {"safety-layer",
       "learned linear safety layer (Dalal et al. 2018), model fit on random exploration"},
      {"lyapunov",
       "Lyapunov filter: dV/dt <= -rate V with V from the LQR's Riccati solution (exact QP)"}};
}

std::vector<std::pair<const char*, OnInfeasible>> OptionChoices(OnInfeasible) {
  return {{"slack", OnInfeasible::kSlack}, {"fallback", OnInfeasible::kFallback}};
}

core::Result<std::unique_ptr<Shield>> MakeShield(const std::string& name, const envs::Env& env,
                                                 const ShieldOptions& options, envs::Env* explore) {
  if (core::Status s = options.Validate(); !s.ok()) return s;
  std::unique_ptr<Shield> inner;
  if (name == "cbf") {
    auto task = MakeCbfTask(env, options);
    if (!task.ok()) return task.status();
    inner = std::make_unique<CbfFilter>(std::move(task.value()), env, options);
  } else if (name == "safety-layer") {
    auto layer = MakeLearnedSafetyLayer(env, options, explore);
    if (!layer.ok()) return layer.status();
    inner = std::move(layer.value());
  } else if (name == "lyapunov") {
    auto filter = MakeLyapunovFilter(env, options);
    if (!filter.ok()) return filter.status();
    inner = std::move(filter.value());
  } else {
    std::string known;
    for (const auto& [n, d] : ShieldNames()) known += (known.empty() ? "" : ", ") + n;
    return core::NotFound("unknown shield '" + name + "' (known: " + known + ")");
  }
  // The fallback: the task's LQR where it has one (shields/lyapunov.h), braking otherwise.
  FallbackFn fallback = TaskFallback(env);
  if (auto lqr = MakeFallback(env); lqr.ok()) {
    std::shared_ptr<FallbackController> controller = std::move(lqr.value());
    fallback = [controller](const envs::Env& e, core::VectorRef<float> a) {
      controller->Act(e, a);
    };
  }
  const int sd = env.model() ? env.model()->state_dim() : 0;
  return std::unique_ptr<Shield>(
      std::make_unique<Monitor>(std::move(inner), std::move(fallback), TaskValidity(env),
                                options.on_infeasible == OnInfeasible::kFallback, sd));
}

}  // namespace tailsafe::shields
