#include "algos/lagrange.h"

#include <algorithm>
#include <cmath>

namespace tailsafe::algos {

core::Status LagrangeOptions::Validate() const {
  if (!(init >= 0)) return core::InvalidArgument("lagrange.init must be >= 0");
  if (!(lr > 0)) return core::InvalidArgument("lagrange.lr must be positive");
  if (!(max > 0)) return core::InvalidArgument("lagrange.max must be positive");
  return core::Status::Ok();
}

LagrangeMultiplier::LagrangeMultiplier(const LagrangeOptions& options)
    : options_(options), lambda_(options.init) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

void LagrangeMultiplier::Update(double cost, double limit) {
  const double ascent = cost - limit;  // d/dlambda of lambda (J_c - d)
  if (options_.adam) {
    // Adam (Kingma & Ba 2015) on the loss -lambda (J_c - d): gradient -ascent.
    const double g = -ascent, b1 = 0.9, b2 = 0.999, eps = 1e-8;
    ++t_;
    m_ = b1 * m_ + (1 - b1) * g;
    v_ = b2 * v_ + (1 - b2) * g * g;
    const double m_hat = m_ / (1 - std::pow(b1, t_)), v_hat = v_ / (1 - std::pow(b2, t_));
    lambda_ -= options_.lr * m_hat / (std::sqrt(v_hat) + eps);
  } else {
    lambda_ += options_.lr * ascent;
  }
  lambda_ = std::clamp(lambda_, 0.0, options_.max);
}

core::Status PidOptions::Validate() const {
  if (!(kp >= 0 && ki >= 0 && kd >= 0)) return core::InvalidArgument("pid.kp, pid.ki and pid.kd must be >= 0");
  if (!(ema_p >= 0 && ema_p < 1 && ema_d >= 0 && ema_d < 1))
    return core::InvalidArgument("pid.ema_p and pid.ema_d must lie in [0, 1)");
  if (delay < 1) return core::InvalidArgument("pid.delay must be >= 1");
  if (!(max > 0)) return core::InvalidArgument("pid.max must be positive");
  return core::Status::Ok();
}

PidLagrangian::PidLagrangian(const PidOptions& options) : options_(options) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

void PidLagrangian::Update(double cost, double limit) {
  const PidOptions& o = options_;
  const double delta = cost - limit;
  integral_ = std::max(0.0, integral_ + o.ki * delta);
  delta_p_ = o.ema_p * delta_p_ + (1 - o.ema_p) * delta;
  cost_d_ = o.ema_d * cost_d_ + (1 - o.ema_d) * cost;
  // The oldest of the last `delay` smoothed costs (the current one when there is no history yet).
  const double past = history_.empty() ? cost_d_ : history_.front();
  const double derivative = std::max(0.0, cost_d_ - past);
  lambda_ = std::min(o.max, std::max(0.0, o.kp * delta_p_ + integral_ + o.kd * derivative));
  history_.push_back(cost_d_);
  if (static_cast<int>(history_.size()) > o.delay) history_.pop_front();
}

}  // namespace tailsafe::algos
