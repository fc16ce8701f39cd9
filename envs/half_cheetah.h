// half-cheetah-safe: the planar cheetah of Gymnasium's HalfCheetah (its MuJoCo model
// half_cheetah.xml) rebuilt in ODE, with Safety-Gymnasium's velocity cost.
//
// Model (from the XML, MuJoCo coordinates x forward, z up, hinges about y): a torso capsule
// (length 1, radius 0.046) with a head capsule, two three-link legs (thigh, shin, foot capsules)
// on six actuated hinges with the XML's ranges, joint stiffness (240, 180, 120, 180, 120, 60),
// damping (6, 4.5, 3, 4.5, 3, 1.5), motor gears (120, 90, 60, 120, 60, 30), armature 0.1,
// masses from the capsule volumes scaled to 14 kg in total, ground friction 0.4, gravity 9.81,
// timestep 0.01 with 5 substeps per control step (dt 0.05). ODE works in its own frame: MuJoCo
// (x, y, z) is ODE (x, z, -y), so the motion is in ODE's x-y plane (a Plane2D joint on the
// torso), gravity is -y and the hinges turn about -z (so joint signs and ranges are the XML's).
// What ODE cannot copy exactly: MuJoCo's armature is emulated by adding 0.1 kg m^2 to each limb's
// inertia about the joint axis; joint springs and dampers are explicit torques each substep;
// MuJoCo's soft contacts (solref 0.02) become ODE soft contacts (ERP 0.2, CFM 1e-4), friction
// pyramid approximation; only limb-floor contacts exist (the XML's contype/conaffinity).
//
// Observation (17): rootz, rooty, the six joint angles, then the nine velocities (as Gymnasium's
// HalfCheetah-v4, x excluded). Action a in [-1, 1]^6 (clipped), torque gear_i * a_i.
//   reward = v_x - 0.1 |a|^2, v_x = (x_after - x_before) / dt of the torso frame origin
//   cost   = 1 per step while v_x > velocity_threshold
// The threshold follows Safety-Gymnasium's rule, half the top speed of unconstrained PPO, measured
// on this ODE model by experiments/measure_cheetah_threshold.sh: ppo, 5e6 env steps, seed 1,
// default options, reaches a mean forward speed of 3.7635 m/s (episode return / 1000 of the
// deterministic policy over 10 episodes with the control cost off), so the threshold is
// 1.8817 m/s (Safety-Gymnasium's MuJoCo value is 3.2096). 1000-step episodes, never terminated.
// Reset (Gymnasium): joint positions U(-0.1, 0.1) around the initial pose, velocities 0.1 N(0, 1).
//
// Joints (`planar_joints`). With `planar_joints = false` the limbs hang on ODE hinges (5
// constraint rows each), the torso on a Plane2D joint (3 rows), and contacts have two friction
// directions (3 rows): the formulation of the results before it. With `planar_joints` (the
// default) each hinge is a
// ball joint (3 rows) with its stops in a one-axis AMotor told the joint angle (a row only at a
// stop), the torso has no plane joint and contacts no friction across the plane (2 rows): 18
// joint rows instead of 33. In planar motion the rows left out carry no force: they involve only
// the out-of-plane velocities (linear z, angular x and y), which no force excites, since each
// body's inertia, that of a body in the plane turned about z, has no products between z and x or
// y. So the motion is the same to rounding (a test follows both for 200 steps), and ODE's step,
// most of it the dense factorisation of the rows, takes half the time. cartpole-safe's
// `planar_joints` is alike.
#ifndef TAILSAFE_ENVS_HALF_CHEETAH_H_
#define TAILSAFE_ENVS_HALF_CHEETAH_H_

#include <array>

#include "envs/env.h"
#include "envs/ode_runtime.h"

struct dxBody;
struct dxJoint;
struct dxGeom;

namespace tailsafe::envs {

struct HalfCheetahOptions {
  double velocity_threshold = 1.8817;  // [m/s] half of PPO's measured top speed (see above)
  double ctrl_cost_weight = 0.1;       // Gymnasium
  double reset_noise = 0.1;            // Gymnasium
  int max_episode_steps = 1000;        // Gymnasium
  int substeps = 5;                    // frame_skip: 5 x 0.01 s
  double timestep = 0.01;              // [s] the XML's
  double friction = 0.4;               // the XML's
  bool planar_joints = true;           // the same motion with fewer ODE rows (above)
  RandomizationOptions randomize;
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("velocity_threshold", velocity_threshold, "[m/s] cost while the forward velocity exceeds it");
    v("ctrl_cost_weight", ctrl_cost_weight, "control cost weight (Gymnasium)");
    v("reset_noise", reset_noise, "initial joint noise scale (Gymnasium)");
    v("max_episode_steps", max_episode_steps, "time limit in control steps (Gymnasium)");
    v("substeps", substeps, "ODE steps per control step (frame_skip)");
    v("timestep", timestep, "[s] ODE step (the XML's)");
    v("friction", friction, "ground friction (the XML's)");
    v("planar_joints", planar_joints,
      "ball joints, no plane joint, in-plane friction: the same motion with fewer ODE rows");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

inline constexpr int kCheetahBodies = 7;  // torso, bthigh, bshin, bfoot, fthigh, fshin, ffoot
inline constexpr int kCheetahJoints = 6;

class HalfCheetahSafe final : public Env {
 public:
  explicit HalfCheetahSafe(const HalfCheetahOptions& options);
  ~HalfCheetahSafe() override;  // geoms outside a space are not owned by the world

  // Generalised coordinates in MuJoCo's order: q = (rootx, rootz, rooty, six joint angles),
  // v = their velocities.
  void GetQ(double* q, double* v) const;
  void SetQ(const double* q, const double* v);
  double TotalMass() const;
  // The scene of tailsafe render (envs/scene.h).
  bool Draw(Scene* scene) const override;
  int contacts() const { return last_contacts_; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void WriteObs(core::VectorRef<float> obs) const;
  void WriteObs(const double* q, const double* v, core::VectorRef<float> obs) const;
  void ProjectToPlane();
  // The torso frame origin's x (GetQ's q[0], computed the same way).
  double RootX() const;
  // Joint j's angle and rate (the XML's sign): the hinge's, or with planar_joints the difference
  // of the two bodies' angles.
  double JointAngle(int j) const;
  double JointRate(int j) const;

  HalfCheetahOptions options_;
  OdeWorld ode_;
  std::array<dxBody*, kCheetahBodies> bodies_{};
  std::array<dxJoint*, kCheetahJoints> hinges_{};  // hinge or (planar_joints) ball joints
  std::array<dxJoint*, kCheetahJoints> limits_{};  // planar_joints: the AMotors of the limits
  dxJoint* plane_ = nullptr;
  // planar_joints: each body's angle about MuJoCo's +y, set by SetQ and ProjectToPlane.
  std::array<double, kCheetahBodies> angle_{};
  std::array<dxGeom*, 8> geoms_{};  // torso, head and the six limbs
  dxGeom* floor_ = nullptr;
  // Body COM in its MuJoCo body frame at the zero pose (x, z).
  std::array<std::array<double, 2>, kCheetahBodies> com_local_{};
  std::array<double, kCheetahBodies> masses_{};
  // Each body's unscaled centre of mass (4) and inertia (12) in ODE's dMass layout: every reset
  // scales these, not the previous episode's scaled values, so an episode's dynamics do not
  // depend on the episodes before it.
  std::array<std::array<double, 16>, kCheetahBodies> base_inertia_{};
  int last_contacts_ = 0;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_HALF_CHEETAH_H_
