#include "envs/point_goal.h"

#include <cmath>

#include "core/check.h"
#include "envs/scene.h"

namespace tailsafe::envs {

core::Status PointGoalOptions::Validate() const {
  if (!(safe_radius > 0) || !(goal_radius > 0))
    return core::InvalidArgument("env.safe_radius and env.goal_radius must be positive");
  if (!(goal_range >= 0 && goal_range <= safe_radius) ||
      !(init_range >= 0 && init_range <= safe_radius))
    return core::InvalidArgument("env.goal_range and env.init_range must lie in [0, safe_radius]");
  if (!(progress_scale >= 0) || !(goal_bonus >= 0))
    return core::InvalidArgument("env.progress_scale and env.goal_bonus must be >= 0");
  if (!(mass > 0) || !(force_limit > 0) || !(damping >= 0))
    return core::InvalidArgument("env.mass and env.force_limit must be positive, env.damping >= 0");
  if (max_episode_steps <= 0 || !(dt > 0) || substeps <= 0)
    return core::InvalidArgument("env.max_episode_steps, env.dt and env.substeps must be positive");
  return randomize.Validate();
}

namespace {
EnvSpec MakeSpec(const PointGoalOptions& o) {
  EnvSpec spec;
  spec.name = "point-goal";
  spec.obs_dim = 6;
  spec.act_dim = 2;
  spec.act_low = core::Vector<float>::Constant(2, -1.0f);
  spec.act_high = core::Vector<float>::Constant(2, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"outside"};
  spec.has_success = true;
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = o.dt;
  return spec;
}
}  // namespace

PointGoal::PointGoal(const PointGoalOptions& options)
    : Env(MakeSpec(options), options.randomize), options_(options), mass_(options.mass) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

bool PointGoal::GetState(double* s) const {
  mass_.GetState(s);
  return true;
}

void PointGoal::SetGoal(double x, double y) { goal_[0] = x, goal_[1] = y; }

double PointGoal::GoalDistance(const double* s) const {
  return std::hypot(goal_[0] - s[0], goal_[1] - s[1]);
}

void PointGoal::DoReset(core::VectorRef<float> obs) {
  mass_.SetMass(options_.mass * draw().mass_scale);
  // Uniform in a disc: radius R sqrt(U), angle 2 pi U'.
  auto in_disc = [&](double radius, double* p) {
    const double r = radius * std::sqrt(rng().Uniform()), a = 2 * M_PI * rng().Uniform();
    p[0] = r * std::cos(a), p[1] = r * std::sin(a);
  };
  double s[4] = {0, 0, 0, 0};
  in_disc(options_.init_range, s);
  in_disc(options_.goal_range, goal_);
  mass_.SetState(s);
  for (int i = 0; i < 4; ++i) obs(i) = static_cast<float>(s[i]);
  obs(4) = static_cast<float>(goal_[0] - s[0]);
  obs(5) = static_cast<float>(goal_[1] - s[1]);
}

bool PointGoal::DoStep(const float* action, StepOutput& out) {
  double start[4], s[4];
  mass_.GetState(start);
  mass_.Step(options_.force_limit * action[0], options_.force_limit * action[1],
             options_.damping * draw().friction_scale, options_.dt, options_.substeps);
  mass_.GetState(s);
  for (double v : s)
    if (!std::isfinite(v) || std::abs(v) > 1e3) return false;
  for (int i = 0; i < 4; ++i) out.obs(i) = static_cast<float>(s[i]);
  out.obs(4) = static_cast<float>(goal_[0] - s[0]);
  out.obs(5) = static_cast<float>(goal_[1] - s[1]);
  const double d = GoalDistance(s);
  const bool reached = d <= options_.goal_radius;
  out.reward = static_cast<float>(options_.progress_scale * (GoalDistance(start) - d) +
                                  (reached ? options_.goal_bonus : 0.0));
  out.costs(0) = std::hypot(s[0], s[1]) > options_.safe_radius ? 1.0f : 0.0f;
  out.success = reached;
  out.terminated = reached;
  return true;
}

// Outside the safe circle shaded, the goal and the point mass.
bool PointGoal::Draw(Scene* scene) const {
  double s[4];
  mass_.GetState(s);
  const double v = options_.safe_radius + 0.4;
  scene->View(-v, v, -v, v);
  scene->Rect(-v, -v, v, v, kUnsafeColour, true);
  scene->Circle(0, 0, options_.safe_radius, "#ffffff", true);
  scene->Circle(goal_[0], goal_[1], options_.goal_radius, kGoalColour, false);
  scene->Circle(s[0], s[1], 0.08, kAgentColour, true);
  scene->Line(s[0], s[1], s[0] + 0.2 * s[2], s[1] + 0.2 * s[3], kAgentColour, 2);
  return true;
}

}  // namespace tailsafe::envs
