#include "envs/env.h"

#include <cmath>
#include <limits>

namespace tailsafe::envs {

using core::InvalidArgument;
using core::Status;

void StepOutput::Resize(const EnvSpec& spec) {
  obs = core::Vector<float>::Zero(spec.obs_dim);
  rewards = core::Vector<float>::Zero(spec.num_rewards());
  costs = core::Vector<float>::Zero(spec.num_costs);
}

void StepOutput::CopyFromTask(const StepOutput& task) {
  reward = task.reward;
  rewards = task.rewards;
  costs = task.costs;
  terminated = task.terminated;
  success = task.success;
  collision = task.collision;
  if (task.truncated && !task.terminated) truncated = true;
}

Status RandomizationOptions::Validate() const {
  auto range = [](const char* name, double lo, double hi) -> Status {
    if (!(lo > 0) || !(hi >= lo) || !std::isfinite(hi))
      return InvalidArgument(std::string("env.randomize.") + name + ": need 0 < min <= max, got [" +
                             std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return Status::Ok();
  };
  if (Status s = range("mass_scale", mass_scale_min, mass_scale_max); !s.ok()) return s;
  if (Status s = range("friction_scale", friction_scale_min, friction_scale_max); !s.ok()) return s;
  if (Status s = range("actuator_scale", actuator_scale_min, actuator_scale_max); !s.ok()) return s;
  if (delay_min < 0 || delay_max < delay_min || delay_max > 100)
    return InvalidArgument("env.randomize.delay: need 0 <= min <= max <= 100 control steps");
  if (!(obs_noise_std >= 0) || !(action_noise_std >= 0))
    return InvalidArgument("env.randomize.*_noise_std must be >= 0");
  return Status::Ok();
}

void ControlAffineModel::Derivative(const double* s, const double* a, double* s_dot) const {
  const int n = state_dim(), m = act_dim();
  Drift(s, s_dot);
  double g[64];
  TS_CHECK_LE(n * m, 64);
  InputMatrix(s, g);
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) s_dot[i] += g[j * n + i] * a[j];
}

Env::Env(EnvSpec spec, const RandomizationOptions& randomization)
    : spec_(std::move(spec)), randomization_(randomization) {
  const Status s = randomization.Validate();
  TS_CHECK(s.ok()) << s.ToString();  // validated by the factory that built the options
  TS_CHECK(spec_.obs_dim > 0 && spec_.act_dim > 0 && spec_.max_episode_steps > 0);
  if (!spec_.discrete()) {
    TS_CHECK_EQ(spec_.act_low.size(), spec_.act_dim);
    TS_CHECK_EQ(spec_.act_high.size(), spec_.act_dim);
  }
  action_ = core::Vector<float>::Zero(spec_.act_dim);
  actions_ = core::Matrix<float>::Zero(spec_.act_dim, spec_.max_episode_steps);
  for (int i = 0; i <= randomization.delay_max; ++i)
    fifo_.push_back(core::Vector<float>::Zero(spec_.act_dim));
}

void Env::Reset(core::VectorRef<float> obs) {
  TS_CHECK_EQ(obs.size(), spec_.obs_dim);
  started_ = true;
  start_rng_ = rng_;
  start_instabilities_ = instabilities_;
  const RandomizationOptions& r = randomization_;
  draw_.mass_scale = rng_.Uniform(r.mass_scale_min, r.mass_scale_max);
  draw_.friction_scale = rng_.Uniform(r.friction_scale_min, r.friction_scale_max);
  draw_.actuator_scale = rng_.Uniform(r.actuator_scale_min, r.actuator_scale_max);
  draw_.delay =
      r.delay_min +
      static_cast<int>(rng_.UniformInt(static_cast<std::uint64_t>(r.delay_max - r.delay_min + 1)));
  // The delay line starts with the zero action (no force / the first index).
  for (auto& a : fifo_) a.setZero();
  fifo_head_ = 0;
  DoReset(obs);
  if (r.obs_noise_std > 0)
    for (Eigen::Index i = 0; i < obs.size(); ++i)
      obs(i) += static_cast<float>(r.obs_noise_std * rng_.Normal());
  step_ = 0;
  episode_over_ = false;
}

Status Env::Step(core::ConstVectorRef<float> action, StepOutput& out) {
  if (episode_over_)
    return core::FailedPrecondition(spec_.name +
                                    ": Step called with no episode running (call Reset)");
  if (action.size() != spec_.act_dim)
    return InvalidArgument(spec_.name + ": action has " + std::to_string(action.size()) +
                           " entries, expected " + std::to_string(spec_.act_dim));
  for (int i = 0; i < spec_.act_dim; ++i)
    if (!std::isfinite(action(i)))
      return InvalidArgument(spec_.name + ": action[" + std::to_string(i) + "] is not finite");
  const RandomizationOptions& r = randomization_;
  actions_.col(step_) = action;  // step_ < max_episode_steps: the episode truncates there
  if (spec_.discrete()) {
    const float a = action(0);
    if (a != std::floor(a) || a < 0 || a >= static_cast<float>(spec_.num_actions))
      return InvalidArgument(spec_.name + ": discrete action " + std::to_string(a) +
                             " is not an index in [0, " + std::to_string(spec_.num_actions) + ")");
    action_(0) = a;
  } else {
    // Out-of-bound actions are clipped; actuator strength and noise act on the clipped action.
    for (int i = 0; i < spec_.act_dim; ++i) {
      float a = std::clamp(action(i), spec_.act_low(i), spec_.act_high(i));
      if (r.action_noise_std > 0) a += static_cast<float>(r.action_noise_std * rng_.Normal());
      action_(i) = static_cast<float>(a * draw_.actuator_scale);
    }
  }
  // Delay line: the action applied now is the one chosen draw().delay steps ago.
  const float* applied = action_.data();
  if (draw_.delay > 0) {
    const int n = static_cast<int>(fifo_.size());
    fifo_[(fifo_head_ + draw_.delay) % n] = action_;
    applied = fifo_[fifo_head_].data();
    fifo_head_ = (fifo_head_ + 1) % n;
  }
  out.terminated = out.truncated = out.unstable = out.success = out.collision = false;
  const bool stable = DoStep(applied, out);
  ++step_;
  if (!stable) {
    ++instabilities_;
    out.unstable = true;
    out.truncated = true;
    out.terminated = false;
    out.reward = 0;
    out.rewards.setZero();
    out.costs.setZero();
  } else {
    if (r.obs_noise_std > 0)
      for (Eigen::Index i = 0; i < out.obs.size(); ++i)
        out.obs(i) += static_cast<float>(r.obs_noise_std * rng_.Normal());
    if (!out.terminated && step_ >= spec_.max_episode_steps) out.truncated = true;
  }
  episode_over_ = out.terminated || out.truncated;
  return Status::Ok();
}

void Env::SaveState(core::StateWriter& w) const {
  w(started_, started_ ? start_rng_ : rng_, started_ ? start_instabilities_ : instabilities_);
  w(static_cast<std::int64_t>(started_ ? step_ : 0));
  for (int t = 0; started_ && t < step_; ++t)
    for (int i = 0; i < spec_.act_dim; ++i) w(actions_(i, t));
}

Status Env::LoadState(core::StateReader& r) {
  bool started = false;
  core::Rng rng(0);
  std::int64_t instabilities = 0, steps = 0;
  r(started, rng, instabilities, steps);
  if (!r.status().ok()) return r.status();
  if (steps < 0 || steps > spec_.max_episode_steps)
    return core::DataLoss(spec_.name + ": state snapshot with " + std::to_string(steps) +
                          " steps in the episode");
  core::Matrix<float> actions(spec_.act_dim, steps);
  for (std::int64_t t = 0; t < steps; ++t)
    for (int i = 0; i < spec_.act_dim; ++i) r(actions(i, t));
  if (!r.status().ok()) return r.status();
  rng_ = rng;
  instabilities_ = instabilities;
  if (!started) return Status::Ok();
  core::Vector<float> obs(spec_.obs_dim);
  StepOutput out;
  out.Resize(spec_);
  Reset(obs);
  for (std::int64_t t = 0; t < steps; ++t) {
    if (Status s = Step(actions.col(t), out); !s.ok()) return s;
  }
  return Status::Ok();
}

SafetyDescription::SafetyDescription(int state_dim, int act_dim)
    : input_offset(Eigen::VectorXd::Zero(act_dim)),
      input_scale(Eigen::VectorXd::Ones(act_dim)),
      validity(Eigen::VectorXd::Constant(state_dim, std::numeric_limits<double>::infinity())),
      fallback_gain(Eigen::MatrixXd::Zero(act_dim, state_dim)) {}

void SafetyDescription::AddBounds(int i, double limit, int degree) {
  for (double sign : {1.0, -1.0}) {
    Barrier bar;
    bar.n = Eigen::VectorXd::Zero(validity.size());
    bar.n(i) = sign;
    bar.b = limit;
    bar.degree = degree;
    barriers.push_back(bar);
  }
}

}  // namespace tailsafe::envs
