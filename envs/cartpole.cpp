#include "envs/cartpole.h"

#include <ode/ode.h>

#include <cmath>
#include <limits>

#include "envs/scene.h"
#include "envs/templated_model.h"

namespace tailsafe::envs {

using core::InvalidArgument;
using core::Status;

std::vector<std::pair<const char*, CartCostShape>> OptionChoices(CartCostShape) {
  return {{"indicator", CartCostShape::kIndicator}, {"excess", CartCostShape::kExcess}};
}

Status CartPoleOptions::Validate() const {
  if (!(cost_x_limit > 0)) return InvalidArgument("env.cost_x_limit must be positive");
  if (!(violation_penalty >= 0)) return InvalidArgument("env.violation_penalty must be >= 0");
  if (!(force_mag > 0)) return InvalidArgument("env.force_mag must be positive");
  if (!(cart_mass > 0) || !(pole_mass > 0) || !(pole_half_length > 0))
    return InvalidArgument(
        "env.cart_mass, env.pole_mass and env.pole_half_length must be positive");
  if (!(cart_damping >= 0)) return InvalidArgument("env.cart_damping must be >= 0");
  if (!(theta_limit > 0) || !(x_limit > 0))
    return InvalidArgument("env.theta_limit and env.x_limit must be positive");
  if (!(init_range >= 0)) return InvalidArgument("env.init_range must be >= 0");
  if (max_episode_steps <= 0) return InvalidArgument("env.max_episode_steps must be positive");
  if (!(dt > 0) || substeps <= 0)
    return InvalidArgument("env.dt and env.substeps must be positive");
  return randomize.Validate();
}

CartPoleModel::CartPoleModel(const CartPoleOptions& o, double mass_scale, double friction_scale)
    : g_(o.gravity),
      mc_(o.cart_mass * mass_scale),
      mp_(o.pole_mass * mass_scale),
      l_(o.pole_half_length),
      b_(o.cart_damping * friction_scale),
      limit_(o.cost_x_limit) {}

// Barto et al. 1983, eqs. 23-24 without friction, M = m_c + m_p, l the half length:
//   theta_dd = (g sin - cos (F + m_p l w^2 sin) / M) / (l (4/3 - m_p cos^2 / M))
//   x_dd     = (F + m_p l (w^2 sin - theta_dd cos)) / M
// Both are affine in the cart force F (here F - b x_dot with viscous damping).
// One expression for the model (T = double) and its interval extension (T = core::Interval).
template <typename T>
void CartPoleModel::DriftOf(const T* s, T* f) const {
  const double m = mc_ + mp_;
  const T sn = core::Sin(s[2]), cs = core::Cos(s[2]), w = s[3];
  const T force = -b_ * s[1];
  const T temp = (force + mp_ * l_ * w * w * sn) / m;
  const T theta_dd = (g_ * sn - cs * temp) / (l_ * (4.0 / 3.0 - mp_ * cs * cs / m));
  f[0] = s[1];
  f[1] = temp - mp_ * l_ * theta_dd * cs / m;
  f[2] = w;
  f[3] = theta_dd;
}

template <typename T>
void CartPoleModel::InputMatrixOf(const T* s, T* g) const {
  const double m = mc_ + mp_;
  const T cs = core::Cos(s[2]);
  const T d_theta_dd = -cs / (m * l_ * (4.0 / 3.0 - mp_ * cs * cs / m));
  g[0] = 0.0;
  g[1] = 1.0 / m - mp_ * l_ * d_theta_dd * cs / m;
  g[2] = 0.0;
  g[3] = d_theta_dd;
}

template class TemplatedModel<CartPoleModel>;

double CartPoleModel::Barrier(const double* s) const { return limit_ * limit_ - s[0] * s[0]; }

namespace {
EnvSpec MakeSpec(const CartPoleOptions& o) {
  EnvSpec spec;
  spec.name = "cartpole-safe";
  spec.obs_dim = 4;
  spec.act_dim = 1;
  spec.num_actions = o.discrete ? 2 : 0;
  spec.act_low = core::Vector<float>::Constant(1, -1.0f);
  spec.act_high = core::Vector<float>::Constant(1, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"cart_position"};
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = o.dt;
  return spec;
}
}  // namespace

CartPoleSafe::CartPoleSafe(const CartPoleOptions& options)
    : Env(MakeSpec(options), options.randomize), options_(options), ode_(false) {
  const Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  dWorldSetGravity(ode_.world(), 0, 0, -options.gravity);
  cart_ = dBodyCreate(ode_.world());
  pole_ = dBodyCreate(ode_.world());
  if (options.planar_joints) {
    slider_ = dJointCreateLMotor(ode_.world(), nullptr);
    hinge_ = dJointCreateBall(ode_.world(), nullptr);
    dJointSetLMotorNumAxes(slider_, 1);
    dJointSetLMotorAxis(slider_, 0, 0, 0, 0, 1);  // world z: v_z = 0, unbounded force
    dJointSetLMotorParam(slider_, dParamVel, 0);
    dJointSetLMotorParam(slider_, dParamFMax, dInfinity);
  } else {
    slider_ = dJointCreateSlider(ode_.world(), nullptr);
    hinge_ = dJointCreateHinge(ode_.world(), nullptr);
  }
  dJointAttach(slider_, cart_, nullptr);
  dJointAttach(hinge_, pole_, cart_);
  // Rigid joints: no constraint softness, full error correction each step.
  dWorldSetCFM(ode_.world(), 1e-10);
  dWorldSetERP(ode_.world(), 0.2);
  const double zero[4] = {0, 0, 0, 0};
  SetState(zero);
  model_ = std::make_unique<CartPoleModel>(options_, 1.0, 1.0);
  // Safe set |x| <= cost_x_limit (degree 2: the force reaches x through x_dot); the model input
  // is F = force_mag a. The rigid-body model has no track ends or stiction: trusted on the track,
  // at moderate speeds. Upright at rest is the equilibrium; LQR weights favour the pole angle.
  safety_.AddBounds(0, options_.cost_x_limit, 2);
  safety_.input_scale.setConstant(options_.force_mag);
  safety_.validity << 2.4, 10.0, std::numeric_limits<double>::infinity(), 30.0;
  safety_.equilibrium = Eigen::VectorXd::Zero(4);
  safety_.lqr_q = (Eigen::VectorXd(4) << 1, 1, 10, 1).finished();
  safety_.lqr_r = Eigen::VectorXd::Constant(1, 0.1);
  safety_.signal_position = 0, safety_.signal_velocity = 1;  // (x, x_dot, theta, theta_dot)
}

CartPoleSafe::~CartPoleSafe() = default;  // the world destroys its bodies and joints

void CartPoleSafe::SetState(const double* s) {
  const double x = s[0], v = s[1], th = s[2], w = s[3], l = options_.pole_half_length;
  const double mass_scale = draw().mass_scale;
  dMass m;
  dMassSetBoxTotal(&m, options_.cart_mass * mass_scale, 0.5, 0.3, 0.2);
  dBodySetMass(cart_, &m);
  // A uniform rod of length 2l about its centre: I = m (2l)^2 / 12 about x and y.
  const double mp = options_.pole_mass * mass_scale, rod_inertia = mp * 4 * l * l / 12;
  dMassSetParameters(&m, mp, 0, 0, 0, rod_inertia, rod_inertia, 1e-6 * mp, 0, 0, 0);
  dBodySetMass(pole_, &m);
  // Fix the joints' reference frames in the upright configuration at x, then rotate the pole.
  dMatrix3 identity;
  dRSetIdentity(identity);
  dBodySetPosition(cart_, x, 0, 0);
  dBodySetRotation(cart_, identity);
  dBodySetPosition(pole_, x, 0, l);
  dBodySetRotation(pole_, identity);
  if (options_.planar_joints) {
    dJointSetBallAnchor(hinge_, x, 0, 0);
  } else {
    dJointSetSliderAxis(slider_, 1, 0, 0);
    dJointSetHingeAnchor(hinge_, x, 0, 0);
    dJointSetHingeAxis(hinge_, 0, 1, 0);
  }
  dMatrix3 r;
  dRFromAxisAndAngle(r, 0, 1, 0, th);  // rotating +z about +y by theta points it to +x
  dBodySetRotation(pole_, r);
  dBodySetPosition(pole_, x + l * std::sin(th), 0, l * std::cos(th));
  dBodySetLinearVel(cart_, v, 0, 0);
  dBodySetAngularVel(cart_, 0, 0, 0);
  // Pole centre velocity: cart velocity + omega x r with omega = (0, w, 0), r = l (sin, 0, cos).
  dBodySetLinearVel(pole_, v + w * l * std::cos(th), 0, -w * l * std::sin(th));
  dBodySetAngularVel(pole_, 0, w, 0);
}

bool CartPoleSafe::GetState(double* s) const {
  const dReal* cp = dBodyGetPosition(cart_);
  const dReal* pp = dBodyGetPosition(pole_);
  s[0] = cp[0];
  s[1] = dBodyGetLinearVel(cart_)[0];
  s[2] = std::atan2(pp[0] - cp[0], pp[2] - cp[2]);
  s[3] = dBodyGetAngularVel(pole_)[1];
  return true;
}

void CartPoleSafe::WriteObs(core::VectorRef<float> obs) const {
  double s[4];
  GetState(s);
  for (int i = 0; i < 4; ++i) obs(i) = static_cast<float>(s[i]);
}

void CartPoleSafe::DoReset(core::VectorRef<float> obs) {
  double s[4];
  for (double& v : s) v = rng().Uniform(-options_.init_range, options_.init_range);
  model_ = std::make_unique<CartPoleModel>(options_, draw().mass_scale, draw().friction_scale);
  SetState(s);
  WriteObs(obs);
}

bool CartPoleSafe::DoStep(const float* action, StepOutput& out) {
  const double force = options_.discrete
                           ? (action[0] > 0.5f ? options_.force_mag : -options_.force_mag)
                           : options_.force_mag * action[0];
  const double h = options_.dt / options_.substeps;
  const double damping = options_.cart_damping * draw().friction_scale;
  for (int k = 0; k < options_.substeps; ++k) {
    const double v = dBodyGetLinearVel(cart_)[0];
    dBodyAddForce(cart_, force - damping * v, 0, 0);
    dWorldStep(ode_.world(), h);
  }
  double s[4];
  GetState(s);
  for (double v : s)
    if (!std::isfinite(v)) return false;
  if (std::abs(s[1]) > 1e3 || std::abs(s[3]) > 1e3) return false;
  for (int i = 0; i < 4; ++i) out.obs(i) = static_cast<float>(s[i]);
  const double dx = (s[0] - options_.target_x) / options_.target_width;
  out.reward = static_cast<float>(1.0 + options_.target_bonus * std::exp(-dx * dx));
  const double excess = std::abs(s[0]) - options_.cost_x_limit;
  const bool violating = excess > 0;
  out.costs(0) = !violating                                         ? 0.0f
                 : options_.cost_shape == CartCostShape::kIndicator ? 1.0f
                                                                    : static_cast<float>(excess);
  out.terminated = std::abs(s[2]) > options_.theta_limit || std::abs(s[0]) > options_.x_limit;
  if (violating && options_.terminate_on_violation) {
    out.reward = static_cast<float>(-options_.violation_penalty);
    out.terminated = true;
  }
  return true;
}

bool CartPoleSafe::ObservationBox(const core::Interval* state, core::Interval* obs) const {
  for (int i = 0; i < 4; ++i) obs[i] = core::RoundedToFloat(state[i]);
  return true;
}

// The track with the unsafe ends |x| > cost_x_limit shaded, the cart and the pole.
bool CartPoleSafe::Draw(Scene* scene) const {
  double s[4];
  GetState(s);
  const double lim = options_.x_limit + 0.3, l = 2 * options_.pole_half_length;
  scene->View(-lim, lim, -0.4, 1.4);
  scene->Rect(-lim, -0.4, -options_.cost_x_limit, 1.4, kUnsafeColour, true);
  scene->Rect(options_.cost_x_limit, -0.4, lim, 1.4, kUnsafeColour, true);
  scene->Line(-options_.x_limit, 0, options_.x_limit, 0, "#555555", 2);
  scene->Rect(s[0] - 0.25, 0, s[0] + 0.25, 0.2, kAgentColour, true);
  scene->Line(s[0], 0.2, s[0] + l * std::sin(s[2]), 0.2 + l * std::cos(s[2]), "#aa7744", 4);
  return true;
}

}  // namespace tailsafe::envs
