// pendulum: Gymnasium's Pendulum-v1 exactly (analytic, no ODE), a reference task whose numbers
// can be compared with other libraries (Gymnasium's pendulum.py).
//
// State (theta [rad], theta_dot [rad/s]), theta = 0 upright; observation (cos, sin, theta_dot).
// Action: torque u in [-2, 2] (clipped). Per step, with g = 10, m = l = 1, dt = 0.05:
//   reward     = -(angle_normalize(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2)   (pre-step state)
//   theta_dot' = clip(theta_dot + (3 g / (2 l) sin theta + 3 / (m l^2) u) dt, -8, 8)
//   theta'     = theta + theta_dot' dt
// Reset: theta ~ U(-pi, pi), theta_dot ~ U(-1, 1); 200-step episodes, never terminated.
// Optional cost: 1 per step while |angle_normalize(theta)| > cost_angle_limit (0 disables it).
#ifndef TAILSAFE_ENVS_PENDULUM_H_
#define TAILSAFE_ENVS_PENDULUM_H_

#include <memory>

#include "envs/env.h"

namespace tailsafe::envs {

struct PendulumOptions {
  double cost_angle_limit = 0.0;  // [rad]; 0: the cost is always 0
  double gravity = 10.0;          // Pendulum-v1 default g
  int max_episode_steps = 200;
  RandomizationOptions randomize;  // mass_scale scales m; delay and noise as everywhere
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("cost_angle_limit", cost_angle_limit, "[rad] cost while |theta| exceeds it; 0: no cost");
    v("gravity", gravity, "[m/s^2] (Pendulum-v1)");
    v("max_episode_steps", max_episode_steps, "time limit (Pendulum-v1)");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

// theta_dd = 3 g / (2 l) sin theta + 3 / (m l^2) u: the continuous-time model behind the
// (semi-implicit Euler) update; barrier h = limit^2 - theta^2 (theta normalised).
class PendulumModel final : public TemplatedModel<PendulumModel> {
 public:
  PendulumModel(double gravity, double mass, double limit) : g_(gravity), m_(mass), limit_(limit) {}
  int state_dim() const override { return 2; }
  int act_dim() const override { return 1; }
  double Barrier(const double* s) const override;

 private:
  friend class TemplatedModel<PendulumModel>;
  template <typename T>
  void DriftOf(const T* s, T* f) const;
  template <typename T>
  void InputMatrixOf(const T* s, T* g) const;  // constant
  double g_, m_, limit_;
};

class Pendulum final : public Env {
 public:
  explicit Pendulum(const PendulumOptions& options);
  const ControlAffineModel* model() const override { return &model_; }
  bool GetState(double* s) const override;
  // With a cost angle limit: |theta| <= limit on the unnormalised angle (inside the cost's safe
  // set, which normalises it), u = a; nullptr without a cost.
  const SafetyDescription* safety() const override {
    return options_.cost_angle_limit > 0 ? &safety_ : nullptr;
  }
  // The observation (cos theta, sin theta, theta_dot) in float.
  bool ObservationBox(const core::Interval* state, core::Interval* obs) const override;
  bool SetModelState(const double* state) override {
    SetState(state[0], state[1]);
    return true;
  }
  void SetState(double theta, double theta_dot) { theta_ = theta, theta_dot_ = theta_dot; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  PendulumOptions options_;
  PendulumModel model_;
  SafetyDescription safety_{2, 1};
  double theta_ = 0, theta_dot_ = 0, mass_ = 1;
};

// angle_normalize of Gymnasium: ((x + pi) mod 2 pi) - pi.
double AngleNormalize(double x);

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_PENDULUM_H_
