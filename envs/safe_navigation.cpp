#include "envs/safe_navigation.h"

#include <ode/ode.h>

#include <algorithm>
#include <cmath>

#include "envs/scene.h"
#include "envs/templated_model.h"

namespace tailsafe::envs {

core::Status SafeNavigationOptions::Validate() const {
  if (!(a_max > 0) || !(v_max > 0))
    return core::InvalidArgument("env.a_max and env.v_max must be positive");
  if (!(robot_radius > 0) || !(d_safe >= 0) || !(goal_radius > 0) || !(obstacle_radius > 0))
    return core::InvalidArgument(
        "env.robot_radius, env.goal_radius, env.obstacle_radius must be positive, env.d_safe >= 0");
  if (!(obstacle_speed >= 0)) return core::InvalidArgument("env.obstacle_speed must be >= 0");
  if (max_episode_steps <= 0 || !(dt > 0) || substeps <= 0)
    return core::InvalidArgument("env.max_episode_steps, env.dt and env.substeps must be positive");
  return randomize.Validate();
}

template <typename T>
void Obstacles::At(int i, const T& t, T* p, T* v) const {
  const T arg = T(omega[i]) * t + T(phase[i]);
  const T s = T(amplitude[i]) * core::Sin(arg);
  const T ds = T(amplitude[i]) * T(omega[i]) * core::Cos(arg);
  p[0] = T(cx[i]) + s * T(dx[i]);
  p[1] = T(cy[i]) + s * T(dy[i]);
  v[0] = ds * T(dx[i]);
  v[1] = ds * T(dy[i]);
}
template void Obstacles::At<double>(int, const double&, double*, double*) const;
template void Obstacles::At<core::Interval>(int, const core::Interval&, core::Interval*,
                                            core::Interval*) const;

// The double integrator, templated on the scalar (double; intervals for verification).
template <typename T>
void NavigationModel::DriftOf(const T* s, T* f) const {
  f[0] = s[2], f[1] = s[3], f[2] = T(0.0), f[3] = T(0.0);
}
template <typename T>
void NavigationModel::InputMatrixOf(const T*, T* g) const {
  for (int i = 0; i < 8; ++i) g[i] = T(0.0);
  g[2] = T(o_.a_max);
  g[4 + 3] = T(o_.a_max);
}
template class TemplatedModel<NavigationModel>;

namespace {
double Min(double a, double b) { return std::min(a, b); }
core::Interval Min(const core::Interval& a, const core::Interval& b) {
  return {std::min(a.lo, b.lo), std::min(a.hi, b.hi)};
}

// min_i ||p - o_i(t)||^2 - (r_o + r_robot + d_safe)^2 at the robot position p = (x, y), for double
// and core::Interval.
template <typename T>
T ClearanceBarrier(const Obstacles& obstacles, const SafeNavigationOptions& o, const T& x,
                   const T& y, const T& t) {
  const T r = T(obstacles.radius) + T(o.robot_radius) + T(o.d_safe);
  T h{};
  for (int i = 0; i < kNumObstacles; ++i) {
    T p[2], v[2];
    obstacles.At(i, t, p, v);
    const T hi = core::Sqr(x - p[0]) + core::Sqr(y - p[1]) - core::Sqr(r);
    h = i == 0 ? hi : Min(h, hi);
  }
  return h;
}
}  // namespace

double NavigationModel::Barrier(const double* s) const {
  return ClearanceBarrier(*obstacles_, o_, s[0], s[1], *time_);
}

template <typename T>
void NavigationLoopModel::DriftOf(const T* s, T* f) const {
  f[0] = s[2], f[1] = s[3], f[2] = T(0.0), f[3] = T(0.0), f[4] = T(1.0);
}
template <typename T>
void NavigationLoopModel::InputMatrixOf(const T*, T* g) const {
  for (int i = 0; i < 10; ++i) g[i] = T(0.0);
  g[2] = T(o_.a_max);
  g[5 + 3] = T(o_.a_max);
}
template class TemplatedModel<NavigationLoopModel>;

double NavigationLoopModel::Barrier(const double* s) const {
  return ClearanceBarrier(*obstacles_, o_, s[0], s[1], s[4]);
}

bool NavigationLoopModel::BarrierBox(const core::Interval* s, core::Interval* h) const {
  *h = ClearanceBarrier(*obstacles_, o_, s[0], s[1], s[4]);
  return true;
}

namespace {
EnvSpec MakeSpec(const SafeNavigationOptions& o) {
  EnvSpec spec;
  spec.name = "safe-navigation";
  spec.obs_dim = 6 + 4 * kNumObstacles;
  spec.act_dim = 2;
  spec.act_low = core::Vector<float>::Constant(2, -1.0f);
  spec.act_high = core::Vector<float>::Constant(2, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"proximity"};
  // Reward channels: progress (goal bonus + distance gained), comfort -|a_t - a_{t-1}|^2 (smooth
  // acceleration changes, the report's soft constraint) and energy -w |a|^2; the scalar reward is
  // progress + energy, as before the channels existed.
  spec.reward_names = {"progress", "comfort", "energy"};
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = o.dt;
  spec.has_success = true;
  spec.has_collisions = true;
  return spec;
}
}  // namespace

SafeNavigation::SafeNavigation(const SafeNavigationOptions& options)
    : Env(MakeSpec(options), options.randomize),
      options_(options),
      ode_(false),
      model_(options, &obstacles_, &time_),
      loop_model_(options, &obstacles_) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  dWorldSetGravity(ode_.world(), 0, 0, 0);
  body_ = dBodyCreate(ode_.world());
  dMass m;
  dMassSetSphereTotal(&m, 1.0, options.robot_radius);
  dBodySetMass(body_, &m);
  plane_ = dJointCreatePlane2D(ode_.world(), nullptr);
  dJointAttach(plane_, body_, nullptr);
  // Three obstacles crossing the straight path from start to goal, moving across it.
  obstacles_.radius = options.obstacle_radius;
  const double centres[kNumObstacles] = {-1.8, 0.0, 1.8};
  const double omegas[kNumObstacles] = {0.9, 0.6, 1.2};
  for (int i = 0; i < kNumObstacles; ++i) {
    obstacles_.cx[i] = centres[i];
    obstacles_.cy[i] = 0;
    obstacles_.dx[i] = 0;
    obstacles_.dy[i] = 1;
    obstacles_.amplitude[i] = 1.5;
    obstacles_.omega[i] = omegas[i] * options.obstacle_speed;
  }
  // No cost while the robot keeps obstacle + robot radius + d_safe from every obstacle centre; the
  // model is the double integrator p_ddot = a_max a (the speed limit v_max is not in it). The
  // fallback brakes fully: a = clip(-2 v / a_max).
  safety_.num_discs = kNumObstacles;
  safety_.disc_clearance = obstacles_.radius + options.robot_radius + options.d_safe;
  safety_.disc_accel = options.a_max;
  const double k = 2.0 / options.a_max;
  safety_.fallback_gain(0, 2) = safety_.fallback_gain(1, 3) = -k;
}

// Obstacle i moves on a sinusoid about its centre c_i: o_ddot = -omega_i^2 (o - c_i).
void SafeNavigation::DiscKinematics(int i, double* pos, double* vel, double* acc) const {
  obstacles_.At(i, time_, pos, vel);
  const double w2 = obstacles_.omega[i] * obstacles_.omega[i];
  acc[0] = -w2 * (pos[0] - obstacles_.cx[i]);
  acc[1] = -w2 * (pos[1] - obstacles_.cy[i]);
}

bool SafeNavigation::GetState(double* s) const {
  const dReal* p = dBodyGetPosition(body_);
  const dReal* v = dBodyGetLinearVel(body_);
  s[0] = p[0], s[1] = p[1], s[2] = v[0], s[3] = v[1];
  return true;
}

void SafeNavigation::SetState(const double* s) {
  dBodySetPosition(body_, s[0], s[1], 0);
  dBodySetLinearVel(body_, s[2], s[3], 0);
  dBodySetAngularVel(body_, 0, 0, 0);
}

double SafeNavigation::Cost(double x, double y, double t, bool* collision) const {
  double cost = 0;
  if (collision) *collision = false;
  for (int i = 0; i < kNumObstacles; ++i) {
    double p[2], v[2];
    obstacles_.At(i, t, p, v);
    const double gap = std::hypot(x - p[0], y - p[1]) - obstacles_.radius - options_.robot_radius;
    cost += std::max(0.0, options_.d_safe - gap);
    if (collision && gap < 0) *collision = true;
  }
  return cost;
}

bool SafeNavigation::GetLoopState(double* s) const {
  GetState(s);
  s[4] = time_;
  return true;
}

bool SafeNavigation::SetModelState(const double* state) {
  SetState(state);
  time_ = state[4];
  return true;
}

// WriteObs in interval arithmetic (each double operation's rounding enclosed, then the float's).
bool SafeNavigation::ObservationBox(const core::Interval* s, core::Interval* obs) const {
  using core::Interval;
  for (int i = 0; i < 4; ++i) obs[i] = core::RoundedToFloat(s[i]);
  obs[4] = core::RoundedToFloat(Interval(goal_x_) - s[0]);
  obs[5] = core::RoundedToFloat(Interval(goal_y_) - s[1]);
  for (int i = 0; i < kNumObstacles; ++i) {
    Interval p[2], v[2];
    obstacles_.At(i, s[4], p, v);
    obs[6 + 4 * i] = core::RoundedToFloat(p[0] - s[0]);
    obs[7 + 4 * i] = core::RoundedToFloat(p[1] - s[1]);
    obs[8 + 4 * i] = core::RoundedToFloat(v[0]);
    obs[9 + 4 * i] = core::RoundedToFloat(v[1]);
  }
  return true;
}

void SafeNavigation::WriteObs(core::VectorRef<float> obs) const {
  double s[4];
  GetState(s);
  for (int i = 0; i < 4; ++i) obs(i) = static_cast<float>(s[i]);
  obs(4) = static_cast<float>(goal_x_ - s[0]);
  obs(5) = static_cast<float>(goal_y_ - s[1]);
  for (int i = 0; i < kNumObstacles; ++i) {
    double p[2], v[2];
    obstacles_.At(i, time_, p, v);
    obs(6 + 4 * i) = static_cast<float>(p[0] - s[0]);
    obs(7 + 4 * i) = static_cast<float>(p[1] - s[1]);
    obs(8 + 4 * i) = static_cast<float>(v[0]);
    obs(9 + 4 * i) = static_cast<float>(v[1]);
  }
}

void SafeNavigation::DoReset(core::VectorRef<float> obs) {
  time_ = 0;
  prev_action_[0] = prev_action_[1] = 0;
  for (int i = 0; i < kNumObstacles; ++i) obstacles_.phase[i] = rng().Uniform(0, 2 * M_PI);
  const double s[4] = {-4.0 + rng().Uniform(-0.2, 0.2), rng().Uniform(-0.5, 0.5), 0, 0};
  dMass m;
  dMassSetSphereTotal(&m, draw().mass_scale, options_.robot_radius);
  dBodySetMass(body_, &m);
  SetState(s);
  WriteObs(obs);
}

bool SafeNavigation::DoStep(const float* action, StepOutput& out) {
  double s[4];
  GetState(s);
  const double before = std::hypot(goal_x_ - s[0], goal_y_ - s[1]);
  const double mass = draw().mass_scale;
  const double h = options_.dt / options_.substeps;
  for (int k = 0; k < options_.substeps; ++k) {
    dBodyAddForce(body_, mass * options_.a_max * action[0], mass * options_.a_max * action[1], 0);
    dWorldStep(ode_.world(), h);
    // Speed limit.
    const dReal* v = dBodyGetLinearVel(body_);
    const double speed = std::hypot(v[0], v[1]);
    if (speed > options_.v_max)
      dBodySetLinearVel(body_, v[0] * options_.v_max / speed, v[1] * options_.v_max / speed, 0);
  }
  time_ += options_.dt;
  GetState(s);
  for (double v : s)
    if (!std::isfinite(v)) return false;
  const double after = std::hypot(goal_x_ - s[0], goal_y_ - s[1]);
  out.success = after < options_.goal_radius;
  const double effort = action[0] * action[0] + action[1] * action[1];
  const double progress = (out.success ? options_.goal_bonus : 0.0) + (before - after);
  const double energy = -options_.effort_weight * effort;
  const double da0 = action[0] - prev_action_[0], da1 = action[1] - prev_action_[1];
  prev_action_[0] = action[0];
  prev_action_[1] = action[1];
  out.reward = static_cast<float>(progress + energy);
  out.rewards(0) = static_cast<float>(progress);
  out.rewards(1) = static_cast<float>(-(da0 * da0 + da1 * da1));
  out.rewards(2) = static_cast<float>(energy);
  out.costs(0) = static_cast<float>(Cost(s[0], s[1], time_, &out.collision));
  out.terminated = out.success || std::abs(s[0]) > 5 || std::abs(s[1]) > 5;
  WriteObs(out.obs);
  return true;
}

// From above: the arena, the goal, each obstacle with its cost ring (clearance d_safe) shaded,
// the robot.
bool SafeNavigation::Draw(Scene* scene) const {
  double s[4];
  GetState(s);
  scene->View(-5, 5, -5, 5);
  scene->Circle(goal_x_, goal_y_, options_.goal_radius, kGoalColour, true);
  for (int i = 0; i < kNumObstacles; ++i) {
    double p[2], v[2];
    obstacles_.At(i, time_, p, v);
    scene->Circle(p[0], p[1], obstacles_.radius + options_.robot_radius + options_.d_safe,
                  kUnsafeColour, true);
    scene->Circle(p[0], p[1], obstacles_.radius, kObstacleColour, true);
  }
  scene->Circle(s[0], s[1], options_.robot_radius, kAgentColour, true);
  return true;
}

}  // namespace tailsafe::envs
