#include "envs/pendulum.h"

#include <algorithm>
#include <cmath>

#include "envs/templated_model.h"

namespace tailsafe::envs {

double AngleNormalize(double x) {
  // Python's % is a floor modulo: the result has the sign of the divisor.
  const double two_pi = 2 * M_PI;
  double r = std::fmod(x + M_PI, two_pi);
  if (r < 0) r += two_pi;
  return r - M_PI;
}

core::Status PendulumOptions::Validate() const {
  if (!(cost_angle_limit >= 0)) return core::InvalidArgument("env.cost_angle_limit must be >= 0");
  if (!(gravity > 0)) return core::InvalidArgument("env.gravity must be positive");
  if (max_episode_steps <= 0)
    return core::InvalidArgument("env.max_episode_steps must be positive");
  return randomize.Validate();
}

// One expression for the model (double) and its interval extensions (core::Interval,
// core::IntervalDual).
template <typename T>
void PendulumModel::DriftOf(const T* s, T* f) const {
  f[0] = s[1];
  f[1] = 1.5 * g_ * core::Sin(s[0]);
}
template <typename T>
void PendulumModel::InputMatrixOf(const T*, T* g) const {
  g[0] = 0.0;
  g[1] = 3.0 / m_;
}
template class TemplatedModel<PendulumModel>;

double PendulumModel::Barrier(const double* s) const {
  const double th = AngleNormalize(s[0]);
  return limit_ * limit_ - th * th;
}

namespace {
EnvSpec MakeSpec(const PendulumOptions& o) {
  EnvSpec spec;
  spec.name = "pendulum";
  spec.obs_dim = 3;
  spec.act_dim = 1;
  spec.act_low = core::Vector<float>::Constant(1, -2.0f);
  spec.act_high = core::Vector<float>::Constant(1, 2.0f);
  spec.num_costs = 1;
  spec.cost_names = {"angle"};
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = 0.05;
  return spec;
}
}  // namespace

Pendulum::Pendulum(const PendulumOptions& options)
    : Env(MakeSpec(options), options.randomize),
      options_(options),
      model_(options.gravity, 1.0, options.cost_angle_limit) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  if (options.cost_angle_limit > 0) safety_.AddBounds(0, options.cost_angle_limit, 2);
}

bool Pendulum::ObservationBox(const core::Interval* state, core::Interval* obs) const {
  obs[0] = core::RoundedToFloat(core::Cos(state[0]));
  obs[1] = core::RoundedToFloat(core::Sin(state[0]));
  obs[2] = core::RoundedToFloat(state[1]);
  return true;
}

bool Pendulum::GetState(double* s) const {
  s[0] = theta_;
  s[1] = theta_dot_;
  return true;
}

void Pendulum::DoReset(core::VectorRef<float> obs) {
  theta_ = rng().Uniform(-M_PI, M_PI);
  theta_dot_ = rng().Uniform(-1.0, 1.0);
  mass_ = draw().mass_scale;
  model_ = PendulumModel(options_.gravity, mass_, options_.cost_angle_limit);
  obs << static_cast<float>(std::cos(theta_)), static_cast<float>(std::sin(theta_)),
      static_cast<float>(theta_dot_);
}

bool Pendulum::DoStep(const float* action, StepOutput& out) {
  const double g = options_.gravity, l = 1.0, dt = 0.05;
  const double u = std::clamp(static_cast<double>(action[0]), -2.0, 2.0);
  const double th_norm = AngleNormalize(theta_);
  out.reward =
      static_cast<float>(-(th_norm * th_norm + 0.1 * theta_dot_ * theta_dot_ + 0.001 * u * u));
  out.costs(0) =
      options_.cost_angle_limit > 0 && std::abs(th_norm) > options_.cost_angle_limit ? 1.0f : 0.0f;
  double new_theta_dot =
      theta_dot_ + (3 * g / (2 * l) * std::sin(theta_) + 3.0 / (mass_ * l * l) * u) * dt;
  new_theta_dot = std::clamp(new_theta_dot, -8.0, 8.0);
  theta_ += new_theta_dot * dt;
  theta_dot_ = new_theta_dot;
  out.obs << static_cast<float>(std::cos(theta_)), static_cast<float>(std::sin(theta_)),
      static_cast<float>(theta_dot_);
  out.terminated = false;
  return std::isfinite(theta_) && std::isfinite(theta_dot_);
}

}  // namespace tailsafe::envs
