// point-goal: the design document's Point-Circle, "navigate to a goal while staying inside a
// safe circular region", with point-circle's point mass (envs/point_circle.h: 1 kg, force
// 2 N at |a| = 1, damping 1 N s/m, dt 0.05 s in 5 ODE substeps). Each episode draws the start
// uniformly in the disc of radius init_range and the goal uniformly in the disc of radius
// goal_range, both inside the safe circle of radius safe_radius. Observation (x, y, u, v,
// g_x - x, g_y - y). Per step, with d_t the distance to the goal after the step:
//   reward = progress_scale (d_{t-1} - d_t) + goal_bonus [d_t <= goal_radius]
//   cost   = 1 while sqrt(x^2 + y^2) > safe_radius
// Reaching the goal (d_t <= goal_radius) ends the episode (terminated) as a success, so the
// undiscounted return of a successful episode is progress_scale (d_0 - d_T) + goal_bonus. The
// reward terms are Safety-Gymnasium's Goal task's (reward_distance 1, reward_goal 1, goal size
// 0.3); the safe circle replaces its hazards. 250 steps. No analytic model is exposed (the safe
// set is a disc, not the linear barriers shields and verification take).
#ifndef TAILSAFE_ENVS_POINT_GOAL_H_
#define TAILSAFE_ENVS_POINT_GOAL_H_

#include "envs/env.h"
#include "envs/point_circle.h"

namespace tailsafe::envs {

struct PointGoalOptions {
  double safe_radius = 1.5;     // [m] cost while the distance from the origin exceeds it
  double goal_range = 1.2;      // [m] goal uniform in the disc of this radius
  double init_range = 0.5;      // [m] start uniform in the disc of this radius, at rest
  double goal_radius = 0.3;     // [m] reached within this distance (Safety-Gymnasium goal size)
  double progress_scale = 1.0;  // reward per metre of progress (Safety-Gymnasium)
  double goal_bonus = 1.0;      // reward on reaching the goal (Safety-Gymnasium)
  double mass = 1.0;            // [kg]
  double force_limit = 2.0;     // [N] at |a| = 1
  double damping = 1.0;         // [N s/m] viscous friction (randomised by friction_scale)
  int max_episode_steps = 250;
  double dt = 0.05;  // [s]
  int substeps = 5;
  RandomizationOptions randomize;
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("safe_radius", safe_radius, "[m] cost while the distance from the origin exceeds it");
    v("goal_range", goal_range, "[m] goal uniform in the disc of this radius");
    v("init_range", init_range, "[m] start uniform in the disc of this radius, at rest");
    v("goal_radius", goal_radius, "[m] the goal is reached within this distance");
    v("progress_scale", progress_scale, "reward per metre of progress towards the goal");
    v("goal_bonus", goal_bonus, "reward on reaching the goal (which ends the episode)");
    v("mass", mass, "[kg]");
    v("force_limit", force_limit, "[N] force at |a| = 1");
    v("damping", damping, "[N s/m] viscous friction");
    v("max_episode_steps", max_episode_steps, "time limit in control steps");
    v("dt", dt, "[s] control period");
    v("substeps", substeps, "ODE steps per control step");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

class PointGoal final : public Env {
 public:
  explicit PointGoal(const PointGoalOptions& options);
  const PointGoalOptions& options() const { return options_; }
  bool GetState(double* s) const override;
  bool Draw(Scene* scene) const override;
  // For tests: the point mass's state (x, y, u, v) and the goal, after a Reset.
  void SetState(const double* s) { mass_.SetState(s); }
  void SetGoal(double x, double y);

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  double GoalDistance(const double* s) const;
  PointGoalOptions options_;
  OdePointMass mass_;
  double goal_[2] = {0, 0};
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_POINT_GOAL_H_
