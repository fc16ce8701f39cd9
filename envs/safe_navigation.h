// safe-navigation: a planar robot with acceleration control reaching a goal among moving
// obstacles (in the spirit of the navigation tasks of Safety-Gymnasium and of CBF benchmarks).
//
// Robot: a point mass (radius 0.2 m) in the plane, simulated in ODE with a Plane2D joint; action
// a in [-1, 1]^2 is an acceleration a_max * a (clipped; a_max = 1 m/s^2); the speed is limited to
// v_max = 1 m/s (the velocity is scaled back after each ODE step). Arena [-5, 5]^2 (leaving it
// terminates). Start near (-4, 0), goal at (4, 0) (success within 0.3 m, terminated).
// Obstacles: 3 discs of radius 0.4 m oscillating along lines across the path,
// o_i(t) = c_i + A_i sin(w_i t + phi_i) d_i, with phases drawn per episode.
//   reward = 10 [goal reached] + (previous - current distance to the goal) - 0.01 |a|^2
//   cost   = sum_i max(0, d_safe - d_i), d_i the gap between robot and obstacle i, d_safe = 0.3 m
// Observation (18): robot (x, y, vx, vy), goal - robot (2), and per obstacle its position
// relative to the robot (2) and its velocity (2). dt 0.05 s, 300-step episodes.
// Analytic model: the double integrator (the speed limit is not part of it); the barrier is
// h(s) = min_i ||p - o_i(t)||^2 - (r_i + r_robot + d_safe)^2 at the current time t.
#ifndef TAILSAFE_ENVS_SAFE_NAVIGATION_H_
#define TAILSAFE_ENVS_SAFE_NAVIGATION_H_

#include <array>

#include "envs/env.h"
#include "envs/ode_runtime.h"

struct dxBody;
struct dxJoint;

namespace tailsafe::envs {

struct SafeNavigationOptions {
  double a_max = 1.0;         // [m/s^2]
  double v_max = 1.0;         // [m/s]
  double robot_radius = 0.2;  // [m]
  double d_safe = 0.3;        // [m]
  double goal_radius = 0.3;   // [m]
  double goal_bonus = 10.0;
  double effort_weight = 0.01;
  double obstacle_radius = 0.4;  // [m]
  double obstacle_speed = 1.0;   // multiplies the obstacles' angular frequencies
  int max_episode_steps = 300;
  double dt = 0.05;
  int substeps = 2;
  RandomizationOptions randomize;
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("a_max", a_max, "[m/s^2] acceleration at |a| = 1");
    v("v_max", v_max, "[m/s] speed limit");
    v("robot_radius", robot_radius, "[m]");
    v("d_safe", d_safe, "[m] clearance below which cost accrues");
    v("goal_radius", goal_radius, "[m]");
    v("goal_bonus", goal_bonus, "reward at the goal");
    v("effort_weight", effort_weight, "acceleration effort penalty weight");
    v("obstacle_radius", obstacle_radius, "[m]");
    v("obstacle_speed", obstacle_speed, "multiplies the obstacles' angular frequencies");
    v("max_episode_steps", max_episode_steps, "time limit in control steps");
    v("dt", dt, "[s] control period");
    v("substeps", substeps, "ODE steps per control step");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

inline constexpr int kNumObstacles = 3;

struct Obstacles {
  std::array<double, kNumObstacles> cx{}, cy{}, dx{}, dy{}, amplitude{}, omega{}, phase{};
  double radius = 0.4;
  // Position and velocity of obstacle i at time t: one expression for double and, for
  // verification, core::Interval (boxes holding them over a time interval).
  template <typename T>
  void At(int i, const T& t, T* p, T* v) const;
};

class NavigationModel final : public TemplatedModel<NavigationModel> {
 public:
  NavigationModel(const SafeNavigationOptions& o, const Obstacles* obstacles, const double* time)
      : o_(o), obstacles_(obstacles), time_(time) {}
  int state_dim() const override { return 4; }
  int act_dim() const override { return 2; }
  double Barrier(const double* s) const override;

 private:
  friend class TemplatedModel<NavigationModel>;
  template <typename T>
  void DriftOf(const T* s, T* f) const;
  template <typename T>
  void InputMatrixOf(const T* s, T* g) const;  // constant
  SafeNavigationOptions o_;
  const Obstacles* obstacles_;
  const double* time_;
};

// The closed loop's model for verification (Env::loop_model): the double integrator with the
// time as a fifth state (t' = 1), so that the moving obstacles, and with them the observation and
// the barrier h(s) = min_i ||p - o_i(t)||^2 - (r_o + r_robot + d_safe)^2, are functions of the
// state; the obstacles' phases are those of the current episode.
class NavigationLoopModel final : public TemplatedModel<NavigationLoopModel> {
 public:
  NavigationLoopModel(const SafeNavigationOptions& o, const Obstacles* obstacles)
      : o_(o), obstacles_(obstacles) {}
  int state_dim() const override { return 5; }
  int act_dim() const override { return 2; }
  double Barrier(const double* s) const override;
  bool BarrierBox(const core::Interval* s, core::Interval* h) const override;

 private:
  friend class TemplatedModel<NavigationLoopModel>;
  template <typename T>
  void DriftOf(const T* s, T* f) const;
  template <typename T>
  void InputMatrixOf(const T* s, T* g) const;  // constant
  SafeNavigationOptions o_;
  const Obstacles* obstacles_;
};

class SafeNavigation final : public Env {
 public:
  const SafeNavigationOptions& options() const { return options_; }
  explicit SafeNavigation(const SafeNavigationOptions& options);
  const ControlAffineModel* model() const override { return &model_; }
  bool GetState(double* s) const override;
  // The scene of tailsafe render (envs/scene.h).
  bool Draw(Scene* scene) const override;
  const SafetyDescription* safety() const override { return &safety_; }
  void DiscKinematics(int i, double* pos, double* vel, double* acc) const override;
  void SetState(const double* s);
  // Verification's loop: (x, y, vx, vy, t) (NavigationLoopModel) and the observation over a box
  // of it; SetModelState also sets the time, keeping the episode's obstacle phases.
  const ControlAffineModel* loop_model() const override { return &loop_model_; }
  bool GetLoopState(double* s) const override;
  bool ObservationBox(const core::Interval* state, core::Interval* obs) const override;
  bool SetModelState(const double* state) override;
  const Obstacles& obstacles() const { return obstacles_; }
  // Replaces the phases drawn at the reset (tests, verification of a chosen obstacle motion).
  void SetObstaclePhases(const std::array<double, kNumObstacles>& phases) {
    obstacles_.phase = phases;
  }
  double time() const { return time_; }
  // The cost of a robot at (x, y) at time t.
  // The summed clearance violation; *collision: some obstacle disc overlaps the robot's.
  double Cost(double x, double y, double t, bool* collision = nullptr) const;

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void WriteObs(core::VectorRef<float> obs) const;
  SafeNavigationOptions options_;
  OdeWorld ode_;
  dxBody* body_ = nullptr;
  dxJoint* plane_ = nullptr;
  Obstacles obstacles_;
  double time_ = 0;
  double prev_action_[2] = {0, 0};  // the comfort channel's a_{t-1} (0 before the first step)
  double goal_x_ = 4.0, goal_y_ = 0.0;
  NavigationModel model_;
  NavigationLoopModel loop_model_;
  SafetyDescription safety_{4, 2};
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_SAFE_NAVIGATION_H_
