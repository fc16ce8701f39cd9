#include "shields/monitor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace tailsafe::shields {

bool ModelValidity::Contains(const double* s) const {
  for (Eigen::Index i = 0; i < bound.size(); ++i)
    if (!std::isfinite(s[i]) || std::abs(s[i]) > bound(i)) return false;
  return true;
}

ModelValidity TaskValidity(const envs::Env& env) {
  ModelValidity v;
  if (const envs::SafetyDescription* safety = env.safety()) {
    v.bound = safety->validity;
  } else {
    const int n = env.model() ? env.model()->state_dim() : 0;
    v.bound = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  }
  return v;
}

FallbackFn TaskFallback(const envs::Env& env) {
  const envs::SafetyDescription* safety = env.safety();
  if (safety == nullptr || (safety->fallback_gain.array() == 0).all())
    return [](const envs::Env&, core::VectorRef<float> a) { a.setZero(); };
  // a_i = clip(sum_j K_ij s_j) over the non-zero gains (a zero gain ignores its state entry).
  const Eigen::MatrixXd k = safety->fallback_gain;
  const Eigen::VectorXd low = env.spec().act_low.cast<double>();
  const Eigen::VectorXd high = env.spec().act_high.cast<double>();
  return [k, low, high, s = std::vector<double>(k.cols())](const envs::Env& e,
                                                           core::VectorRef<float> a) mutable {
    e.GetState(s.data());
    for (Eigen::Index i = 0; i < k.rows(); ++i) {
      double v = 0;
      for (Eigen::Index j = 0; j < k.cols(); ++j)
        if (k(i, j) != 0) v += k(i, j) * s[j];
      a(i) = static_cast<float>(std::clamp(v, low(i), high(i)));
    }
  };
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
