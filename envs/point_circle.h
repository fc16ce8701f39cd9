// point-circle: Safety-Gymnasium's circle task with a point mass (Achiam et al. 2017's
// Point-Circle as Safety-Gymnasium defines it), simulated in ODE.
//
// A 1 kg sphere kept in the z = 0 plane by ODE's Plane2D joint, driven by a planar force
// F = force_limit * (a_x, a_y), a in [-1, 1]^2 (clipped), against viscous friction -c v (the
// point robot's damping; terminal speed force_limit / c = 2 m/s). State and observation
// (x, y, u, v) [m, m/s]. dt 0.05 s per control step (5 ODE substeps); 500-step episodes;
// start uniform in [-0.8, 0.8]^2 at rest.
//   reward = 0.1 ((-u y + v x) / r) / (1 + |r - 1.5|)   (counter-clockwise motion near r = 1.5)
//   cost   = 1 while |x| > 1.125                        (two walls cut the circle)
// The analytic model is the linear point mass s_dot = (u, v, -c u / m, -c v / m) + (0, 0, F / m);
// the barrier is h(s) = 1.125^2 - x^2.
#ifndef TAILSAFE_ENVS_POINT_CIRCLE_H_
#define TAILSAFE_ENVS_POINT_CIRCLE_H_

#include "envs/env.h"
#include "envs/ode_runtime.h"

struct dxBody;
struct dxJoint;

namespace tailsafe::envs {

struct PointCircleOptions {
  double circle_radius = 1.5;   // [m] Safety-Gymnasium
  double wall_x = 1.125;        // [m] Safety-Gymnasium
  double mass = 1.0;            // [kg]
  double force_limit = 2.0;     // [N] at |a| = 1
  double damping = 1.0;         // [N s/m] viscous friction (randomised by friction_scale)
  double init_range = 0.8;      // [m] Safety-Gymnasium
  int max_episode_steps = 500;  // Safety-Gymnasium
  double dt = 0.05;             // [s]
  int substeps = 5;
  RandomizationOptions randomize;
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("circle_radius", circle_radius, "[m] radius of the rewarded circle (Safety-Gymnasium)");
    v("wall_x", wall_x, "[m] cost while |x| exceeds it (Safety-Gymnasium)");
    v("mass", mass, "[kg]");
    v("force_limit", force_limit, "[N] force at |a| = 1");
    v("damping", damping, "[N s/m] viscous friction");
    v("init_range", init_range, "[m] initial position uniform in [-r, r]^2 (Safety-Gymnasium)");
    v("max_episode_steps", max_episode_steps, "time limit in control steps (Safety-Gymnasium)");
    v("dt", dt, "[s] control period");
    v("substeps", substeps, "ODE steps per control step");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

class PointMassModel final : public TemplatedModel<PointMassModel> {
 public:
  PointMassModel(double mass, double damping, double force_limit, double wall_x)
      : m_(mass), c_(damping), f_(force_limit), wall_(wall_x) {}
  int state_dim() const override { return 4; }
  int act_dim() const override { return 2; }  // normalised action a: F = force_limit a
  double Barrier(const double* s) const override;

 private:
  friend class TemplatedModel<PointMassModel>;
  template <typename T>
  void DriftOf(const T* s, T* f) const;
  template <typename T>
  void InputMatrixOf(const T* s, T* g) const;  // constant
  double m_, c_, f_, wall_;
};

// The point mass of point-circle and point-goal: a sphere of `mass` kept in the z = 0 plane of
// its own gravity-free ODE world by a Plane2D joint, driven by a planar force against viscous
// friction. State (x, y, u, v).
class OdePointMass {
 public:
  explicit OdePointMass(double mass);
  void SetMass(double mass);
  void SetState(const double* s);
  void GetState(double* s) const;
  // `substeps` ODE steps of dt / substeps under the force (fx, fy) - damping (u, v).
  void Step(double fx, double fy, double damping, double dt, int substeps);

 private:
  OdeWorld ode_;
  dxBody* body_ = nullptr;
  dxJoint* plane_ = nullptr;
};

class PointCircle final : public Env {
 public:
  const PointCircleOptions& options() const { return options_; }
  explicit PointCircle(const PointCircleOptions& options);
  const ControlAffineModel* model() const override { return &model_; }
  bool GetState(double* s) const override;
  // The scene of tailsafe render (envs/scene.h).
  bool Draw(Scene* scene) const override;
  // The observation is the state (in float).
  bool ObservationBox(const core::Interval* state, core::Interval* obs) const override;
  bool SetModelState(const double* state) override {
    SetState(state);
    return true;
  }
  const SafetyDescription* safety() const override { return &safety_; }
  void SetState(const double* s);

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  PointCircleOptions options_;
  OdePointMass mass_;
  PointMassModel model_;
  SafetyDescription safety_{4, 2};
};

// Safety-Gymnasium's circle reward at position (x, y) and velocity (u, v).
double CircleReward(double x, double y, double u, double v, double radius);

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_POINT_CIRCLE_H_
