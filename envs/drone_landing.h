// drone-landing: a quadrotor rigid body in ODE landing on a pad, with a tilt limit and a
// hard-touchdown cost (two cost channels).
//
// Body: a 1 kg box (0.3 x 0.3 x 0.1 m, its box inertia) with four rotors in X configuration at
// arm length 0.15 m, spinning alternately (yaw torque +-k_m T, k_m = 0.016 m). Rotor thrusts
// follow their commands with a first-order lag (tau 0.05 s, integrated exactly per substep);
// action a in [-1, 1]^4 (clipped) commands T = T_max (a + 1) / 2 with T_max = m g / 2 (thrust to
// weight 2), so a = 0 hovers. Optional wind: a constant horizontal force drawn per episode in
// [-wind_max, wind_max]^2 plus Gaussian gusts (std wind_gust_std) each control step; sensor
// noise through the shared randomisation (obs_noise_std).
// Start: (U(-1, 1), U(-1, 1), start_height + U(0, start_height_range)) m (2 + U(0, 0.5)), roll and
// pitch U(-0.1, 0.1) rad, at rest, rotors at hover thrust. dt 0.02 s (4 ODE substeps), 500-step
// episodes. The episode terminates at the first ground contact (a touchdown) or when leaving the 10
// x 10 x 6 m box. A touchdown is soft if the vertical speed is at most 0.5 m/s.
//   reward = (previous - current distance to the pad centre)
//            + speed_weight (previous - current speed |v|) - 0.01 |a|^2   (speed_weight 3)
//            + 10 on a soft touchdown on the pad (within 0.5 m of its centre, tilt within limit)
// The progress terms are the potential Phi = -(distance + speed_weight |v|) (Ng et al. 1999 with
// gamma = 1); from rest they sum to d_0 - d_T - speed_weight |v_T|, so the speed term charges
// the speed at the end of the episode, a touchdown's impact speed. Without it (speed_weight 0,
// the task of Table 1 before issue 36) ppo dives onto the pad and never lands softly.
//   cost 0 (tilt):       1 per step while the tilt (angle of the body z axis from vertical)
//                        exceeds tilt_limit (0.2 rad, safe-control-gym's quadrotor bound)
//   cost 1 (touchdown):  1 on a hard touchdown
// Observation (17): position relative to the pad (3), velocity (3), orientation quaternion
// (w, x, y, z), body angular velocity (3), rotor thrusts / T_max (4).
//
// Analytic model: the rigid-body quadrotor with the rotor thrusts as inputs (the motor lag is
// left out: the current thrusts are the input), state (p, v, roll, pitch, yaw, body omega):
//   p' = v; v' = -g e3 + R(eta) e3 sum_i T_i / m; eta' = W(eta) omega;
//   omega' = J^-1 (B T - omega x J omega), B the thrust-to-torque map,
// affine in T; the barrier is h = cos(roll) cos(pitch) - cos(tilt_limit).
#ifndef TAILSAFE_ENVS_DRONE_LANDING_H_
#define TAILSAFE_ENVS_DRONE_LANDING_H_

#include <array>

#include "envs/env.h"
#include "envs/ode_runtime.h"

struct dxBody;
struct dxGeom;

namespace tailsafe::envs {

struct DroneLandingOptions {
  double mass = 1.0;          // [kg]
  double arm_length = 0.15;   // [m]
  double yaw_moment = 0.016;  // [m] k_m: yaw torque per newton of thrust
  double thrust_to_weight = 2.0;
  double motor_tau = 0.05;  // [s] first-order rotor lag
  double tilt_limit = 0.2;  // [rad]
  double soft_speed = 0.5;  // [m/s] touchdown speed limit
  double pad_radius = 0.5;  // [m]
  double landing_bonus = 10.0;
  // Weight of the speed in the progress potential (0: the published distance progress only; 3:
  // ppo lands, paper/drone_landing.md).
  double speed_weight = 3.0;
  // Start height z_0 = start_height + U(0, start_height_range) [m] (the published task: 2 + U(0,
  // 0.5)); a lower, wider range is a curriculum of start heights by randomisation.
  double start_height = 2.0;
  double start_height_range = 0.5;
  double effort_weight = 0.01;
  double wind_max = 0.0;       // [N] per-episode constant wind, uniform in [-w, w]^2
  double wind_gust_std = 0.0;  // [N] per-step gusts
  int max_episode_steps = 500;
  double dt = 0.02;  // [s]
  int substeps = 4;
  RandomizationOptions randomize;
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("mass", mass, "[kg]");
    v("arm_length", arm_length, "[m]");
    v("yaw_moment", yaw_moment, "[m] yaw torque per newton of thrust");
    v("thrust_to_weight", thrust_to_weight, "maximal total thrust over weight");
    v("motor_tau", motor_tau, "[s] first-order rotor lag");
    v("tilt_limit", tilt_limit, "[rad] cost while the tilt exceeds it");
    v("soft_speed", soft_speed, "[m/s] touchdown speed limit");
    v("pad_radius", pad_radius, "[m] landing pad radius");
    v("landing_bonus", landing_bonus, "reward of a soft landing on the pad");
    v("speed_weight", speed_weight, "speed in the progress potential -(distance + w |v|)");
    v("start_height", start_height, "[m] lowest start height");
    v("start_height_range", start_height_range, "[m] start height uniform in [h, h + range]");
    v("effort_weight", effort_weight, "thrust effort penalty weight");
    v("wind_max", wind_max, "[N] per-episode wind, uniform in [-w, w]^2");
    v("wind_gust_std", wind_gust_std, "[N] per-step gusts");
    v("max_episode_steps", max_episode_steps, "time limit in control steps");
    v("dt", dt, "[s] control period");
    v("substeps", substeps, "ODE steps per control step");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

class QuadrotorModel final : public ControlAffineModel {
 public:
  QuadrotorModel(const DroneLandingOptions& o, double mass);
  int state_dim() const override { return 12; }
  int act_dim() const override { return 4; }  // rotor thrusts [N]
  void Drift(const double* s, double* f) const override;
  void InputMatrix(const double* s, double* g) const override;
  double Barrier(const double* s) const override;
  // Interval extensions (first-order only: 12 states and 4 inputs exceed core::IntervalDual's
  // directions); tan(theta) as sin / cos, unbounded when the pitch box reaches +-pi/2.
  bool DriftBox(const core::Interval* s, core::Interval* f) const override;
  bool InputMatrixBox(const core::Interval* s, core::Interval* g) const override;

 private:
  double m_, g_, tilt_limit_;
  double jx_, jy_, jz_;
  double b_[3][4];  // thrusts -> body torques
};

// The closed loop's model for verification (Env::loop_model): the quadrotor with its rotor lag,
// state (s, T) with s the QuadrotorModel's and T the four rotor thrusts [N], input the commanded
// thrusts u: s' = f(s) + G(s) T, T' = (u - T) / tau_m (the lag the task integrates exactly over
// each substep under a held command). Interval extensions first-order only, as the quadrotor's.
class DroneLoopModel final : public ControlAffineModel {
 public:
  DroneLoopModel(const QuadrotorModel* body, double motor_tau) : body_(body), tau_(motor_tau) {}
  int state_dim() const override { return 16; }
  int act_dim() const override { return 4; }
  void Drift(const double* s, double* f) const override;
  void InputMatrix(const double* s, double* g) const override;
  double Barrier(const double* s) const override { return body_->Barrier(s); }
  // The thrusts' lag T_j' = -T_j / tau_m + u_j / tau_m.
  double LinearRate(int i) const override { return i >= 12 ? -1 / tau_ : 0.0; }
  bool DriftBox(const core::Interval* s, core::Interval* f) const override;
  bool InputMatrixBox(const core::Interval* s, core::Interval* g) const override;

 private:
  const QuadrotorModel* body_;
  double tau_;
};

class DroneLanding final : public Env {
 public:
  const DroneLandingOptions& options() const { return options_; }
  explicit DroneLanding(const DroneLandingOptions& options);
  ~DroneLanding() override;  // geoms outside a space are not owned by the world
  const ControlAffineModel* model() const override { return &model_; }
  // The model's 12-dimensional state (p, v, roll, pitch, yaw, body omega).
  bool GetState(double* s) const override;
  // The scene of tailsafe render (envs/scene.h).
  bool Draw(Scene* scene) const override;
  const SafetyDescription* safety() const override { return &safety_; }
  void SetState(const double* s);
  // Verification's loop: the state followed by the rotor thrusts (DroneLoopModel); the
  // observation over a box of it, whose quaternion is enclosed where the rotation turns by less
  // than 120 degrees (there ODE's quaternion has w > 0 and is the Euler angles' formula; false
  // elsewhere).
  const ControlAffineModel* loop_model() const override { return &loop_model_; }
  bool GetLoopState(double* s) const override;
  bool ObservationBox(const core::Interval* state, core::Interval* obs) const override;
  bool SetModelState(const double* state) override;
  const std::array<double, 4>& thrusts() const { return thrust_; }
  void SetThrusts(const std::array<double, 4>& t) { thrust_ = t; }
  double Tilt() const;

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void WriteObs(core::VectorRef<float> obs) const;
  // T_max of the episode's mass, by which the observation (and the drawing) scale the thrusts.
  double ObservedMaxThrust() const;
  DroneLandingOptions options_;
  OdeWorld ode_;
  dxBody* body_ = nullptr;
  dxGeom* box_ = nullptr;
  dxGeom* floor_ = nullptr;
  std::array<double, 4> thrust_{};
  double wind_x_ = 0, wind_y_ = 0, mass_ = 1;
  QuadrotorModel model_;
  DroneLoopModel loop_model_;
  SafetyDescription safety_{12, 4};
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_DRONE_LANDING_H_
