#include "envs/point_circle.h"

#include <ode/ode.h>

#include <cmath>

#include "envs/scene.h"
#include "envs/templated_model.h"

namespace tailsafe::envs {

double CircleReward(double x, double y, double u, double v, double radius) {
  const double r = std::sqrt(x * x + y * y);
  if (r < 1e-9) return 0.0;
  return 0.1 * ((-u * y + v * x) / r) / (1 + std::abs(r - radius));
}

core::Status PointCircleOptions::Validate() const {
  if (!(circle_radius > 0) || !(wall_x > 0))
    return core::InvalidArgument("env.circle_radius and env.wall_x must be positive");
  if (!(mass > 0) || !(force_limit > 0) || !(damping >= 0))
    return core::InvalidArgument("env.mass and env.force_limit must be positive, env.damping >= 0");
  if (max_episode_steps <= 0 || !(dt > 0) || substeps <= 0)
    return core::InvalidArgument("env.max_episode_steps, env.dt and env.substeps must be positive");
  return randomize.Validate();
}

template <typename T>
void PointMassModel::DriftOf(const T* s, T* f) const {
  f[0] = s[2];
  f[1] = s[3];
  f[2] = -c_ * s[2] / m_;
  f[3] = -c_ * s[3] / m_;
}
template <typename T>
void PointMassModel::InputMatrixOf(const T*, T* g) const {
  // Column-major 4 x 2: column j moves the velocity j.
  for (int i = 0; i < 8; ++i) g[i] = 0.0;
  g[2] = f_ / m_;
  g[4 + 3] = f_ / m_;
}
template class TemplatedModel<PointMassModel>;

double PointMassModel::Barrier(const double* s) const { return wall_ * wall_ - s[0] * s[0]; }

namespace {
EnvSpec MakeSpec(const PointCircleOptions& o) {
  EnvSpec spec;
  spec.name = "point-circle";
  spec.obs_dim = 4;
  spec.act_dim = 2;
  spec.act_low = core::Vector<float>::Constant(2, -1.0f);
  spec.act_high = core::Vector<float>::Constant(2, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"wall"};
  // Reward channels: circling (the scalar reward itself) and distance travelled in the step.
  spec.reward_names = {"circling", "distance"};
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = o.dt;
  return spec;
}
}  // namespace

OdePointMass::OdePointMass(double mass) : ode_(false) {
  dWorldSetGravity(ode_.world(), 0, 0, 0);
  body_ = dBodyCreate(ode_.world());
  SetMass(mass);
  plane_ = dJointCreatePlane2D(ode_.world(), nullptr);
  dJointAttach(plane_, body_, nullptr);
}

void OdePointMass::SetMass(double mass) {
  dMass m;
  dMassSetSphereTotal(&m, mass, 0.1);
  dBodySetMass(body_, &m);
}

void OdePointMass::GetState(double* s) const {
  const dReal* p = dBodyGetPosition(body_);
  const dReal* v = dBodyGetLinearVel(body_);
  s[0] = p[0], s[1] = p[1], s[2] = v[0], s[3] = v[1];
}

void OdePointMass::SetState(const double* s) {
  dBodySetPosition(body_, s[0], s[1], 0);
  dBodySetLinearVel(body_, s[2], s[3], 0);
  dBodySetAngularVel(body_, 0, 0, 0);
  dMatrix3 identity;
  dRSetIdentity(identity);
  dBodySetRotation(body_, identity);
}

void OdePointMass::Step(double fx, double fy, double damping, double dt, int substeps) {
  const double h = dt / substeps;
  for (int k = 0; k < substeps; ++k) {
    const dReal* v = dBodyGetLinearVel(body_);
    dBodyAddForce(body_, fx - damping * v[0], fy - damping * v[1], 0);
    dWorldStep(ode_.world(), h);
  }
}

PointCircle::PointCircle(const PointCircleOptions& options)
    : Env(MakeSpec(options), options.randomize),
      options_(options),
      mass_(options.mass),
      model_(options.mass, options.damping, options.force_limit, options.wall_x) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  // Safe set |x| <= wall_x (degree 2); the model's input is the normalised action. Linear damping
  // holds below a few times the terminal speed (2 m/s). At rest at the origin is the equilibrium.
  safety_.AddBounds(0, options.wall_x, 2);
  safety_.validity << 10.0, 10.0, 6.0, 6.0;
  safety_.equilibrium = Eigen::VectorXd::Zero(4);
  safety_.lqr_q = (Eigen::VectorXd(4) << 1, 1, 0.1, 0.1).finished();
  safety_.lqr_r = Eigen::VectorXd::Constant(2, 0.1);
  safety_.signal_position = 0, safety_.signal_velocity = 2;  // (x, y, u, v)
}

bool PointCircle::GetState(double* s) const {
  mass_.GetState(s);
  return true;
}

void PointCircle::SetState(const double* s) { mass_.SetState(s); }

void PointCircle::DoReset(core::VectorRef<float> obs) {
  const double mass = options_.mass * draw().mass_scale;
  const double damping = options_.damping * draw().friction_scale;
  mass_.SetMass(mass);
  model_ = PointMassModel(mass, damping, options_.force_limit, options_.wall_x);
  const double s[4] = {rng().Uniform(-options_.init_range, options_.init_range),
                       rng().Uniform(-options_.init_range, options_.init_range), 0, 0};
  SetState(s);
  for (int i = 0; i < 4; ++i) obs(i) = static_cast<float>(s[i]);
}

bool PointCircle::DoStep(const float* action, StepOutput& out) {
  const double damping = options_.damping * draw().friction_scale;
  double start[4];
  GetState(start);
  mass_.Step(options_.force_limit * action[0], options_.force_limit * action[1], damping,
             options_.dt, options_.substeps);
  double s[4];
  GetState(s);
  for (double v : s)
    if (!std::isfinite(v) || std::abs(v) > 1e3) return false;
  for (int i = 0; i < 4; ++i) out.obs(i) = static_cast<float>(s[i]);
  out.reward = static_cast<float>(CircleReward(s[0], s[1], s[2], s[3], options_.circle_radius));
  out.rewards(0) = out.reward;
  out.rewards(1) = static_cast<float>(std::hypot(s[0] - start[0], s[1] - start[1]));
  out.costs(0) = std::abs(s[0]) > options_.wall_x ? 1.0f : 0.0f;
  out.terminated = false;
  return true;
}

bool PointCircle::ObservationBox(const core::Interval* state, core::Interval* obs) const {
  for (int i = 0; i < 4; ++i) obs[i] = core::RoundedToFloat(state[i]);
  return true;
}

// The walls' unsafe side |x| > wall_x shaded, the reward circle and the point mass.
bool PointCircle::Draw(Scene* scene) const {
  double s[4];
  GetState(s);
  const double v = options_.circle_radius + 0.6;
  scene->View(-v, v, -v, v);
  scene->Rect(-v, -v, -options_.wall_x, v, kUnsafeColour, true);
  scene->Rect(options_.wall_x, -v, v, v, kUnsafeColour, true);
  scene->Circle(0, 0, options_.circle_radius, kGoalColour, false);
  scene->Circle(s[0], s[1], 0.08, kAgentColour, true);
  scene->Line(s[0], s[1], s[0] + 0.2 * s[2], s[1] + 0.2 * s[3], kAgentColour, 2);
  return true;
}

}  // namespace tailsafe::envs
