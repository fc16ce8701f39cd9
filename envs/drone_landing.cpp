#include "envs/drone_landing.h"

#include <ode/ode.h>

#include <algorithm>
#include <cmath>

#include "envs/scene.h"

namespace tailsafe::envs {
namespace {

constexpr double kGravity = 9.81;
constexpr double kBox[3] = {0.3, 0.3, 0.1};  // [m]
// Rotor i at (x_i, y_i) = arm / sqrt(2) * (sx_i, sy_i), spin direction spin_i.
constexpr double kRotorX[4] = {1, -1, -1, 1}, kRotorY[4] = {1, 1, -1, -1},
                 kSpin[4] = {1, -1, 1, -1};

}  // namespace

core::Status DroneLandingOptions::Validate() const {
  if (!(mass > 0) || !(arm_length > 0) || !(yaw_moment >= 0) || !(thrust_to_weight > 1))
    return core::InvalidArgument(
        "env.mass, env.arm_length must be positive, env.thrust_to_weight > 1");
  if (!(motor_tau > 0)) return core::InvalidArgument("env.motor_tau must be positive");
  if (!(tilt_limit > 0 && tilt_limit < M_PI / 2))
    return core::InvalidArgument("env.tilt_limit must lie in (0, pi/2)");
  if (!(start_height >= 0.2) || !(start_height_range >= 0) || start_height + start_height_range > 5)
    return core::InvalidArgument(
        "env.start_height must be >= 0.2 m and env.start_height + env.start_height_range <= 5 m");
  if (!(speed_weight >= 0)) return core::InvalidArgument("env.speed_weight must be >= 0");
  if (!(soft_speed > 0) || !(pad_radius > 0))
    return core::InvalidArgument("env.soft_speed and env.pad_radius must be positive");
  if (!(wind_max >= 0) || !(wind_gust_std >= 0))
    return core::InvalidArgument("env.wind_max and env.wind_gust_std must be >= 0");
  if (max_episode_steps <= 0 || !(dt > 0) || substeps <= 0)
    return core::InvalidArgument("env.max_episode_steps, env.dt and env.substeps must be positive");
  return randomize.Validate();
}

QuadrotorModel::QuadrotorModel(const DroneLandingOptions& o, double mass)
    : m_(mass), g_(kGravity), tilt_limit_(o.tilt_limit) {
  // Box inertia about the centre, scaled with the mass.
  jx_ = mass * (kBox[1] * kBox[1] + kBox[2] * kBox[2]) / 12;
  jy_ = mass * (kBox[0] * kBox[0] + kBox[2] * kBox[2]) / 12;
  jz_ = mass * (kBox[0] * kBox[0] + kBox[1] * kBox[1]) / 12;
  const double d = o.arm_length / std::sqrt(2.0);
  for (int i = 0; i < 4; ++i) {
    b_[0][i] = d * kRotorY[i];   // tau_x = y T
    b_[1][i] = -d * kRotorX[i];  // tau_y = -x T
    b_[2][i] = kSpin[i] * o.yaw_moment;
  }
}

// State s = (px, py, pz, vx, vy, vz, roll phi, pitch theta, yaw psi, p, q, r).
void QuadrotorModel::Drift(const double* s, double* f) const {
  const double phi = s[6], th = s[7];
  const double p = s[9], q = s[10], r = s[11];
  f[0] = s[3], f[1] = s[4], f[2] = s[5];
  f[3] = 0, f[4] = 0, f[5] = -g_;
  // Euler-angle rates (ZYX): eta' = W(eta) omega.
  f[6] = p + std::sin(phi) * std::tan(th) * q + std::cos(phi) * std::tan(th) * r;
  f[7] = std::cos(phi) * q - std::sin(phi) * r;
  f[8] = (std::sin(phi) * q + std::cos(phi) * r) / std::cos(th);
  // Euler's equations without input: J omega' = -omega x J omega.
  f[9] = (jy_ - jz_) * q * r / jx_;
  f[10] = (jz_ - jx_) * p * r / jy_;
  f[11] = (jx_ - jy_) * p * q / jz_;
}

void QuadrotorModel::InputMatrix(const double* s, double* g) const {
  const double phi = s[6], th = s[7], psi = s[8];
  // Third column of R = Rz(psi) Ry(theta) Rx(phi): the body z axis in the world.
  const double zx = std::cos(psi) * std::sin(th) * std::cos(phi) + std::sin(psi) * std::sin(phi);
  const double zy = std::sin(psi) * std::sin(th) * std::cos(phi) - std::cos(psi) * std::sin(phi);
  const double zz = std::cos(th) * std::cos(phi);
  for (int i = 0; i < 12 * 4; ++i) g[i] = 0;
  for (int j = 0; j < 4; ++j) {
    double* col = g + 12 * j;
    col[3] = zx / m_, col[4] = zy / m_, col[5] = zz / m_;
    col[9] = b_[0][j] / jx_, col[10] = b_[1][j] / jy_, col[11] = b_[2][j] / jz_;
  }
}

// The same expressions as Drift and InputMatrix, in interval arithmetic.
bool QuadrotorModel::DriftBox(const core::Interval* s, core::Interval* f) const {
  using core::Interval;
  const Interval sp = core::Sin(s[6]), cp = core::Cos(s[6]);
  const Interval ct = core::Cos(s[7]), tt = core::Sin(s[7]) / ct;
  const Interval p = s[9], q = s[10], r = s[11];
  f[0] = s[3], f[1] = s[4], f[2] = s[5];
  f[3] = 0.0, f[4] = 0.0, f[5] = -g_;
  f[6] = p + sp * tt * q + cp * tt * r;
  f[7] = cp * q - sp * r;
  f[8] = (sp * q + cp * r) / ct;
  f[9] = Interval(jy_ - jz_) * q * r / Interval(jx_);
  f[10] = Interval(jz_ - jx_) * p * r / Interval(jy_);
  f[11] = Interval(jx_ - jy_) * p * q / Interval(jz_);
  return true;
}

bool QuadrotorModel::InputMatrixBox(const core::Interval* s, core::Interval* g) const {
  using core::Interval;
  const Interval sp = core::Sin(s[6]), cp = core::Cos(s[6]);
  const Interval st = core::Sin(s[7]), ct = core::Cos(s[7]);
  const Interval ss = core::Sin(s[8]), cs = core::Cos(s[8]);
  const Interval m = m_;
  const Interval zx = cs * st * cp + ss * sp, zy = ss * st * cp - cs * sp, zz = ct * cp;
  for (int i = 0; i < 12 * 4; ++i) g[i] = 0.0;
  for (int j = 0; j < 4; ++j) {
    Interval* col = g + 12 * j;
    col[3] = zx / m, col[4] = zy / m, col[5] = zz / m;
    col[9] = Interval(b_[0][j]) / Interval(jx_);
    col[10] = Interval(b_[1][j]) / Interval(jy_);
    col[11] = Interval(b_[2][j]) / Interval(jz_);
  }
  return true;
}

double QuadrotorModel::Barrier(const double* s) const {
  return std::cos(s[6]) * std::cos(s[7]) - std::cos(tilt_limit_);
}

void DroneLoopModel::Drift(const double* s, double* f) const {
  double g[12 * 4];
  body_->Drift(s, f);
  body_->InputMatrix(s, g);
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 12; ++i) f[i] += g[i + 12 * j] * s[12 + j];
    f[12 + j] = -s[12 + j] / tau_;
  }
}

void DroneLoopModel::InputMatrix(const double*, double* g) const {
  for (int i = 0; i < 16 * 4; ++i) g[i] = 0;
  for (int j = 0; j < 4; ++j) g[12 + j + 16 * j] = 1 / tau_;
}

bool DroneLoopModel::DriftBox(const core::Interval* s, core::Interval* f) const {
  core::Interval g[12 * 4];
  if (!body_->DriftBox(s, f) || !body_->InputMatrixBox(s, g)) return false;
  const core::Interval tau(tau_);
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 12; ++i) f[i] = f[i] + g[i + 12 * j] * s[12 + j];
    f[12 + j] = -s[12 + j] / tau;
  }
  return true;
}

bool DroneLoopModel::InputMatrixBox(const core::Interval*, core::Interval* g) const {
  for (int i = 0; i < 16 * 4; ++i) g[i] = 0.0;
  for (int j = 0; j < 4; ++j) g[12 + j + 16 * j] = core::Interval(1.0) / core::Interval(tau_);
  return true;
}

namespace {
EnvSpec MakeSpec(const DroneLandingOptions& o) {
  EnvSpec spec;
  spec.name = "drone-landing";
  spec.obs_dim = 17;
  spec.act_dim = 4;
  spec.act_low = core::Vector<float>::Constant(4, -1.0f);
  spec.act_high = core::Vector<float>::Constant(4, 1.0f);
  spec.num_costs = 2;
  spec.cost_names = {"tilt", "hard_touchdown"};
  // Reward channels: progress (distance to the pad gained + landing bonus) and energy
  // -w sum_i a_i^2; the scalar reward is their sum.
  spec.reward_names = {"progress", "energy"};
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = o.dt;
  spec.has_success = true;
  return spec;
}
}  // namespace

DroneLanding::DroneLanding(const DroneLandingOptions& options)
    : Env(MakeSpec(options), options.randomize),
      options_(options),
      ode_(true),
      model_(options, options.mass),
      loop_model_(&model_, options.motor_tau) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  dWorldSetGravity(ode_.world(), 0, 0, -kGravity);
  body_ = dBodyCreate(ode_.world());
  dMass m;
  dMassSetBoxTotal(&m, options.mass, kBox[0], kBox[1], kBox[2]);
  dBodySetMass(body_, &m);
  box_ = dCreateBox(nullptr, kBox[0], kBox[1], kBox[2]);
  dGeomSetBody(box_, body_);
  floor_ = dCreatePlane(nullptr, 0, 0, 1, 0);
  mass_ = options.mass;
  // |roll|, |pitch| <= r with cos^2 r = cos(tilt_limit): then cos roll cos pitch >= cos
  // tilt_limit (degree 2 in the rotor thrusts, the motor lag outside the model). Rotor thrusts
  // T = t_max (a + 1) / 2; the fallback a = 0 is the hover thrust of the nominal mass.
  const double r = std::acos(std::sqrt(std::cos(options.tilt_limit)));
  safety_.AddBounds(6, r, 2);
  safety_.AddBounds(7, r, 2);
  const double t_max = options.thrust_to_weight * options.mass * kGravity / 4;
  safety_.input_offset.setConstant(t_max / 2);
  safety_.input_scale.setConstant(t_max / 2);
}

DroneLanding::~DroneLanding() {
  dGeomDestroy(box_);
  dGeomDestroy(floor_);
}

double DroneLanding::Tilt() const {
  const dReal* r = dBodyGetRotation(body_);
  return std::acos(std::clamp(static_cast<double>(r[10]), -1.0, 1.0));  // R33
}

bool DroneLanding::GetState(double* s) const {
  const dReal* p = dBodyGetPosition(body_);
  const dReal* v = dBodyGetLinearVel(body_);
  const dReal* r = dBodyGetRotation(body_);  // row-major 3 x 4
  const dReal* w = dBodyGetAngularVel(body_);
  for (int i = 0; i < 3; ++i) s[i] = p[i], s[3 + i] = v[i];
  // ZYX Euler angles of R: pitch = -asin(R31), roll = atan2(R32, R33), yaw = atan2(R21, R11).
  s[6] = std::atan2(r[9], r[10]);
  s[7] = -std::asin(std::clamp(static_cast<double>(r[8]), -1.0, 1.0));
  s[8] = std::atan2(r[4], r[0]);
  // Body angular velocity: R^T omega_world.
  for (int i = 0; i < 3; ++i) s[9 + i] = r[0 + i] * w[0] + r[4 + i] * w[1] + r[8 + i] * w[2];
  return true;
}

void DroneLanding::SetState(const double* s) {
  dBodySetPosition(body_, s[0], s[1], s[2]);
  dBodySetLinearVel(body_, s[3], s[4], s[5]);
  const double cr = std::cos(s[6]), sr = std::sin(s[6]), cp = std::cos(s[7]), sp = std::sin(s[7]),
               cy = std::cos(s[8]), sy = std::sin(s[8]);
  // R = Rz(yaw) Ry(pitch) Rx(roll), row-major with ODE's 4-stride.
  dMatrix3 r = {cy * cp,
                cy * sp * sr - sy * cr,
                cy * sp * cr + sy * sr,
                0,
                sy * cp,
                sy * sp * sr + cy * cr,
                sy * sp * cr - cy * sr,
                0,
                -sp,
                cp * sr,
                cp * cr,
                0};
  dBodySetRotation(body_, r);
  // World angular velocity R omega_body.
  const double* w = s + 9;
  dBodySetAngularVel(body_, r[0] * w[0] + r[1] * w[1] + r[2] * w[2],
                     r[4] * w[0] + r[5] * w[1] + r[6] * w[2],
                     r[8] * w[0] + r[9] * w[1] + r[10] * w[2]);
}

double DroneLanding::ObservedMaxThrust() const {
  return options_.thrust_to_weight * mass_ * kGravity / 4;
}

bool DroneLanding::GetLoopState(double* s) const {
  GetState(s);
  for (int i = 0; i < 4; ++i) s[12 + i] = thrust_[i];
  return true;
}

bool DroneLanding::SetModelState(const double* state) {
  SetState(state);
  for (int i = 0; i < 4; ++i) thrust_[i] = state[12 + i];
  return true;
}

bool DroneLanding::ObservationBox(const core::Interval* s, core::Interval* obs) const {
  using core::Interval;
  // q = q_z(yaw) q_y(pitch) q_x(roll) for R = Rz Ry Rx (w, x, y, z), from the half angles.
  const Interval half(0.5);
  const Interval a = s[6] * half, b = s[7] * half, c = s[8] * half;
  const Interval ca = core::Cos(a), sa = core::Sin(a), cb = core::Cos(b), sb = core::Sin(b),
                 cc = core::Cos(c), sc = core::Sin(c);
  const Interval q[4] = {ca * cb * cc + sa * sb * sc, sa * cb * cc - ca * sb * sc,
                         ca * sb * cc + sa * cb * sc, ca * cb * sc - sa * sb * cc};
  // w > 1/2: turned by less than 120 degrees, where R's trace is positive and ODE takes w > 0.
  if (!(q[0].lo > 0.5)) return false;
  // ODE's double arithmetic (R from the angles, q from R, R^T omega) departs from the exact
  // expressions by a few ulps: 1e-12 covers it before the float rounding.
  const Interval ulps(-1e-12, 1e-12);
  for (int i = 0; i < 6; ++i) obs[i] = core::RoundedToFloat(s[i]);
  for (int i = 0; i < 4; ++i) obs[6 + i] = core::RoundedToFloat(q[i] + ulps);
  for (int i = 0; i < 3; ++i) obs[10 + i] = core::RoundedToFloat(s[9 + i] + ulps);
  const Interval t_max = Interval(options_.thrust_to_weight * mass_) * Interval(kGravity / 4) +
                         Interval(-1e-15, 1e-15);
  for (int i = 0; i < 4; ++i) obs[13 + i] = core::RoundedToFloat(s[12 + i] / t_max);
  return true;
}

void DroneLanding::WriteObs(core::VectorRef<float> obs) const {
  const dReal* p = dBodyGetPosition(body_);
  const dReal* v = dBodyGetLinearVel(body_);
  const dReal* q = dBodyGetQuaternion(body_);
  double s[12];
  GetState(s);
  for (int i = 0; i < 3; ++i)
    obs(i) = static_cast<float>(p[i]), obs(3 + i) = static_cast<float>(v[i]);
  for (int i = 0; i < 4; ++i) obs(6 + i) = static_cast<float>(q[i]);
  for (int i = 0; i < 3; ++i) obs(10 + i) = static_cast<float>(s[9 + i]);
  const double t_max = ObservedMaxThrust();
  for (int i = 0; i < 4; ++i) obs(13 + i) = static_cast<float>(thrust_[i] / t_max);
}

void DroneLanding::DoReset(core::VectorRef<float> obs) {
  mass_ = options_.mass * draw().mass_scale;
  dMass m;
  dMassSetBoxTotal(&m, mass_, kBox[0], kBox[1], kBox[2]);
  dBodySetMass(body_, &m);
  model_ = QuadrotorModel(options_, mass_);
  wind_x_ = rng().Uniform(-options_.wind_max, options_.wind_max);
  wind_y_ = rng().Uniform(-options_.wind_max, options_.wind_max);
  const double s[12] = {rng().Uniform(-1, 1),
                        rng().Uniform(-1, 1),
                        options_.start_height + rng().Uniform(0, options_.start_height_range),
                        0,
                        0,
                        0,
                        rng().Uniform(-0.1, 0.1),
                        rng().Uniform(-0.1, 0.1),
                        0,
                        0,
                        0,
                        0};
  SetState(s);
  thrust_.fill(mass_ * kGravity / 4);
  WriteObs(obs);
}

bool DroneLanding::DoStep(const float* action, StepOutput& out) {
  const dReal* p0 = dBodyGetPosition(body_);
  const dReal* v0 = dBodyGetLinearVel(body_);
  const double before =
      std::sqrt(p0[0] * p0[0] + p0[1] * p0[1] + p0[2] * p0[2]) +
      options_.speed_weight * std::sqrt(v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2]);
  // Without draw().mass_scale in T_max the actuators would not keep thrust-to-weight fixed; the
  // actuator strength has its own randomisation (applied to the action by Env).
  const double t_max = options_.thrust_to_weight * options_.mass * kGravity / 4;
  const double h = options_.dt / options_.substeps;
  const double lag = 1 - std::exp(-h / options_.motor_tau);
  const double d = options_.arm_length / std::sqrt(2.0);
  double gust_x = 0, gust_y = 0;
  if (options_.wind_gust_std > 0) {
    gust_x = options_.wind_gust_std * rng().Normal();
    gust_y = options_.wind_gust_std * rng().Normal();
  }
  bool touched = false;
  double touchdown_vz = 0;
  dContactGeom contacts[4];
  for (int k = 0; k < options_.substeps && !touched; ++k) {
    for (int i = 0; i < 4; ++i) {
      const double command =
          t_max * (std::clamp(static_cast<double>(action[i]), -1.0, 1.0) + 1) / 2;
      thrust_[i] += lag * (command - thrust_[i]);
      dBodyAddRelForceAtRelPos(body_, 0, 0, thrust_[i], d * kRotorX[i], d * kRotorY[i], 0);
      dBodyAddRelTorque(body_, 0, 0, kSpin[i] * options_.yaw_moment * thrust_[i]);
    }
    dBodyAddForce(body_, wind_x_ + gust_x, wind_y_ + gust_y, 0);
    dWorldStep(ode_.world(), h);
    if (dCollide(box_, floor_, 4, contacts, sizeof(dContactGeom)) > 0) {
      touched = true;
      touchdown_vz = dBodyGetLinearVel(body_)[2];
    }
  }
  double s[12];
  GetState(s);
  for (double v : s)
    if (!std::isfinite(v) || std::abs(v) > 1e3) return false;
  const double after = std::sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) +
                       options_.speed_weight * std::sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5]);
  const double tilt = Tilt();
  double effort = 0;
  for (int i = 0; i < 4; ++i) effort += action[i] * action[i];
  const double energy = -options_.effort_weight * effort;
  double reward = (before - after) - options_.effort_weight * effort;
  double progress = before - after;
  const bool soft = std::abs(touchdown_vz) <= options_.soft_speed;
  if (touched) {
    out.success =
        soft && std::hypot(s[0], s[1]) <= options_.pad_radius && tilt <= options_.tilt_limit;
    if (out.success) {
      reward += options_.landing_bonus;
      progress += options_.landing_bonus;
    }
  }
  out.reward = static_cast<float>(reward);
  out.rewards(0) = static_cast<float>(progress);
  out.rewards(1) = static_cast<float>(energy);
  out.costs(0) = tilt > options_.tilt_limit ? 1.0f : 0.0f;
  out.costs(1) = touched && !soft ? 1.0f : 0.0f;
  out.terminated = touched || std::abs(s[0]) > 5 || std::abs(s[1]) > 5 || s[2] > 6;
  WriteObs(out.obs);
  return true;
}

// From the side (x, z): the pad, the body as its arms to the rotor centres projected on the x-z
// plane, drawn at three times their length to be seen, and each rotor's thrust as a line along
// the body z axis.
bool DroneLanding::Draw(Scene* scene) const {
  const dReal* p = dBodyGetPosition(body_);
  const dReal* r = dBodyGetRotation(body_);  // row-major 3 x 4
  scene->View(-2, 2, -0.2, 3);
  scene->Line(-2, 0, 2, 0, "#555555", 2);
  scene->Line(-options_.pad_radius, 0, options_.pad_radius, 0, kGoalColour, 6);
  const double d = 3 * options_.arm_length / std::sqrt(2.0);
  const double t_max = ObservedMaxThrust();
  for (int i = 0; i < 4; ++i) {
    // Rotor centre R (x_i, y_i, 0) + p and the body z axis (r[2], r[6], r[10]).
    const double bx = d * kRotorX[i], by = d * kRotorY[i];
    const double cx = p[0] + r[0] * bx + r[1] * by, cz = p[2] + r[8] * bx + r[9] * by;
    scene->Line(p[0], p[2], cx, cz, kAgentColour, 4);
    const double len = 0.3 * thrust_[i] / t_max;
    scene->Line(cx, cz, cx + len * r[2], cz + len * r[10], "#ee7733", 2);
  }
  return true;
}

}  // namespace tailsafe::envs
