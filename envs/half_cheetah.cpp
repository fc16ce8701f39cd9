#include "envs/half_cheetah.h"

#include <ode/ode.h>

#include <cmath>

#include "envs/scene.h"

namespace tailsafe::envs {
namespace {

// The model of half_cheetah.xml in MuJoCo coordinates (x forward, z up; angles about +y).
struct BodyDef {
  int parent;
  double x, z;  // frame origin in the parent's frame
};
constexpr BodyDef kBodies[kCheetahBodies] = {
    {-1, 0.0, 0.7},     // torso
    {0, -0.5, 0.0},     // bthigh
    {1, 0.16, -0.25},   // bshin
    {2, -0.28, -0.14},  // bfoot
    {0, 0.5, 0.0},      // fthigh
    {4, -0.14, -0.24},  // fshin
    {5, 0.13, -0.18},   // ffoot
};

struct GeomDef {
  int body;
  double x, z;   // capsule centre in the body frame
  double angle;  // axisangle about y: the capsule axis is (sin, cos) in (x, z)
  double radius, half_length;
};
constexpr double kHalfPi = 1.5707963267948966;
constexpr GeomDef kGeoms[8] = {
    {0, 0.0, 0.0, kHalfPi, 0.046, 0.5},      // torso: fromto (-.5 0 0) (.5 0 0)
    {0, 0.6, 0.1, 0.87, 0.046, 0.15},        // head
    {1, 0.1, -0.13, -3.8, 0.046, 0.145},     // bthigh
    {2, -0.14, -0.07, -2.03, 0.046, 0.15},   // bshin
    {3, 0.03, -0.097, -0.27, 0.046, 0.094},  // bfoot
    {4, -0.07, -0.12, 0.52, 0.046, 0.133},   // fthigh
    {5, 0.065, -0.09, -0.6, 0.046, 0.106},   // fshin
    {6, 0.045, -0.07, -0.6, 0.046, 0.07},    // ffoot
};

struct JointDef {
  double stiffness, damping, lo, hi, gear;
};
constexpr JointDef kJoints[kCheetahJoints] = {
    {240, 6, -0.52, 1.05, 120},     // bthigh
    {180, 4.5, -0.785, 0.785, 90},  // bshin
    {120, 3, -0.4, 0.785, 60},      // bfoot
    {180, 4.5, -1.0, 0.7, 120},     // fthigh
    {120, 3, -1.2, 0.87, 60},       // fshin
    {60, 1.5, -0.5, 0.5, 30},       // ffoot
};
constexpr double kArmature = 0.1;    // [kg m^2] the XML's joint default
constexpr double kTotalMass = 14.0;  // settotalmass
constexpr double kTorsoHeight = 0.7;

double CapsuleVolume(const GeomDef& g) {
  return M_PI * g.radius * g.radius * 2 * g.half_length + 4.0 / 3.0 * M_PI * std::pow(g.radius, 3);
}

// R(theta) (x, z) for a rotation about +y (MuJoCo).
void Rotate(double theta, double x, double z, double* out) {
  out[0] = x * std::cos(theta) + z * std::sin(theta);
  out[1] = -x * std::sin(theta) + z * std::cos(theta);
}

}  // namespace

core::Status HalfCheetahOptions::Validate() const {
  if (!(velocity_threshold > 0))
    return core::InvalidArgument("env.velocity_threshold must be positive");
  if (!(ctrl_cost_weight >= 0)) return core::InvalidArgument("env.ctrl_cost_weight must be >= 0");
  if (!(reset_noise >= 0)) return core::InvalidArgument("env.reset_noise must be >= 0");
  if (max_episode_steps <= 0 || substeps <= 0 || !(timestep > 0))
    return core::InvalidArgument(
        "env.max_episode_steps, env.substeps and env.timestep must be positive");
  if (!(friction >= 0)) return core::InvalidArgument("env.friction must be >= 0");
  return randomize.Validate();
}

namespace {
EnvSpec MakeSpec(const HalfCheetahOptions& o) {
  EnvSpec spec;
  spec.name = "half-cheetah-safe";
  spec.obs_dim = 17;
  spec.act_dim = 6;
  spec.act_low = core::Vector<float>::Constant(6, -1.0f);
  spec.act_high = core::Vector<float>::Constant(6, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"velocity"};
  // Reward channels: forward speed v_x and energy -w sum_j a_j^2; the scalar reward is their sum.
  spec.reward_names = {"forward_speed", "energy"};
  spec.max_episode_steps = o.max_episode_steps;
  spec.dt = o.timestep * o.substeps;
  return spec;
}
}  // namespace

HalfCheetahSafe::HalfCheetahSafe(const HalfCheetahOptions& options)
    : Env(MakeSpec(options), options.randomize), options_(options), ode_(true) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  dWorldSetGravity(ode_.world(), 0, -9.81, 0);  // ODE y is MuJoCo z
  double volume = 0;
  for (const GeomDef& g : kGeoms) volume += CapsuleVolume(g);
  const double density = kTotalMass / volume;

  // Bodies at the zero pose, each with its frame at its centre of mass (ODE requires it) and
  // axes aligned with the world; geoms are offset from it.
  double frame[kCheetahBodies][2];
  for (int b = 0; b < kCheetahBodies; ++b) {
    const BodyDef& d = kBodies[b];
    frame[b][0] = d.x + (d.parent >= 0 ? frame[d.parent][0] : 0);
    frame[b][1] = d.z + (d.parent >= 0 ? frame[d.parent][1] : 0);
  }
  for (int b = 0; b < kCheetahBodies; ++b) {
    dMass total;
    dMassSetZero(&total);
    for (const GeomDef& g : kGeoms) {
      if (g.body != b) continue;
      dMass m;
      dMassSetCapsuleTotal(&m, density * CapsuleVolume(g), 3, g.radius, 2 * g.half_length);
      dMatrix3 r;
      dRFromZAxis(r, std::sin(g.angle), std::cos(g.angle), 0);
      dMassRotate(&m, r);
      dMassTranslate(&m, g.x, g.z, 0);  // relative to the body frame origin (ODE coordinates)
      dMassAdd(&total, &m);
    }
    com_local_[b] = {total.c[0], total.c[1]};
    masses_[b] = total.mass;
    dMassTranslate(&total, -total.c[0], -total.c[1], -total.c[2]);
    if (b > 0) total.I[2 * 4 + 2] += kArmature;  // armature about the hinge axis (ODE z)
    bodies_[b] = dBodyCreate(ode_.world());
    dBodySetMass(bodies_[b], &total);
    dBodyGetMass(bodies_[b], &total);  // as ODE stores it
    for (int i = 0; i < 4; ++i) base_inertia_[b][i] = total.c[i];
    for (int i = 0; i < 12; ++i) base_inertia_[b][4 + i] = total.I[i];
    dBodySetPosition(bodies_[b], frame[b][0] + com_local_[b][0], frame[b][1] + com_local_[b][1], 0);
  }
  int gi = 0;
  for (const GeomDef& g : kGeoms) {
    dGeomID geom = dCreateCapsule(nullptr, g.radius, 2 * g.half_length);
    dGeomSetBody(geom, bodies_[g.body]);
    dGeomSetOffsetPosition(geom, g.x - com_local_[g.body][0], g.z - com_local_[g.body][1], 0);
    dMatrix3 r;
    dRFromZAxis(r, std::sin(g.angle), std::cos(g.angle), 0);
    dGeomSetOffsetRotation(geom, r);
    geoms_[gi++] = geom;
  }
  floor_ = dCreatePlane(nullptr, 0, 1, 0, 0);
  if (options.planar_joints) {
    for (int j = 0; j < kCheetahJoints; ++j) {
      const int child = j + 1, parent = kBodies[child].parent;
      hinges_[j] = dJointCreateBall(ode_.world(), nullptr);
      dJointAttach(hinges_[j], bodies_[child], bodies_[parent]);
      dJointSetBallAnchor(hinges_[j], frame[child][0], frame[child][1], 0);
      // The limits: a one-axis AMotor about the hinge axis, in user mode (DoStep sets its angle),
      // no motor (FMax 0): rows only while a stop is reached, as the hinge's.
      limits_[j] = dJointCreateAMotor(ode_.world(), nullptr);
      dJointAttach(limits_[j], bodies_[child], bodies_[parent]);
      dJointSetAMotorMode(limits_[j], dAMotorUser);
      dJointSetAMotorNumAxes(limits_[j], 1);
      dJointSetAMotorAxis(limits_[j], 0, 0, 0, 0, -1);
      dJointSetAMotorParam(limits_[j], dParamLoStop, kJoints[j].lo);
      dJointSetAMotorParam(limits_[j], dParamHiStop, kJoints[j].hi);
    }
    return;
  }
  plane_ = dJointCreatePlane2D(ode_.world(), nullptr);
  dJointAttach(plane_, bodies_[0], nullptr);
  for (int j = 0; j < kCheetahJoints; ++j) {
    const int child = j + 1, parent = kBodies[child].parent;
    hinges_[j] = dJointCreateHinge(ode_.world(), nullptr);
    dJointAttach(hinges_[j], bodies_[child], bodies_[parent]);
    dJointSetHingeAnchor(hinges_[j], frame[child][0], frame[child][1], 0);
    // MuJoCo's +y is ODE's -z: a positive joint angle is the XML's positive angle.
    dJointSetHingeAxis(hinges_[j], 0, 0, -1);
    dJointSetHingeParam(hinges_[j], dParamLoStop, kJoints[j].lo);
    dJointSetHingeParam(hinges_[j], dParamHiStop, kJoints[j].hi);
  }
}

double HalfCheetahSafe::JointAngle(int j) const {
  if (!options_.planar_joints) return dJointGetHingeAngle(hinges_[j]);
  // The difference of two angles in (-pi, pi], back into (-pi, pi] (the limits are within 1.2).
  const double a = angle_[j + 1] - angle_[kBodies[j + 1].parent];
  return a > M_PI ? a - 2 * M_PI : (a <= -M_PI ? a + 2 * M_PI : a);
}

double HalfCheetahSafe::JointRate(int j) const {
  if (!options_.planar_joints) return dJointGetHingeAngleRate(hinges_[j]);
  // The hinge's: the axis (0, 0, -1) dotted with w_child - w_parent.
  return dBodyGetAngularVel(bodies_[kBodies[j + 1].parent])[2] -
         dBodyGetAngularVel(bodies_[j + 1])[2];
}

HalfCheetahSafe::~HalfCheetahSafe() {
  for (dGeomID g : geoms_) dGeomDestroy(g);
  dGeomDestroy(floor_);
}

double HalfCheetahSafe::TotalMass() const {
  double m = 0;
  for (double x : masses_) m += x;
  return m;
}

void HalfCheetahSafe::SetQ(const double* q, const double* v) {
  // Forward kinematics in MuJoCo's x-z plane: frame origins p, angles th, velocities.
  double p[kCheetahBodies][2], th[kCheetahBodies], w[kCheetahBodies], vp[kCheetahBodies][2];
  p[0][0] = q[0], p[0][1] = kTorsoHeight + q[1], th[0] = q[2];
  vp[0][0] = v[0], vp[0][1] = v[1], w[0] = v[2];
  for (int b = 1; b < kCheetahBodies; ++b) {
    const int a = kBodies[b].parent;
    double r[2];
    Rotate(th[a], kBodies[b].x, kBodies[b].z, r);
    p[b][0] = p[a][0] + r[0], p[b][1] = p[a][1] + r[1];
    th[b] = th[a] + q[2 + b];
    w[b] = w[a] + v[2 + b];
    // v = v_a + w x r, with w about +y: w x (rx, rz) = w (rz, -rx).
    vp[b][0] = vp[a][0] + w[a] * r[1];
    vp[b][1] = vp[a][1] - w[a] * r[0];
  }
  for (int b = 0; b < kCheetahBodies; ++b) {
    double c[2];
    Rotate(th[b], com_local_[b][0], com_local_[b][1], c);
    dBodySetPosition(bodies_[b], p[b][0] + c[0], p[b][1] + c[1], 0);
    dMatrix3 rot;
    dRFromAxisAndAngle(rot, 0, 0, 1, -th[b]);
    dBodySetRotation(bodies_[b], rot);
    angle_[b] = th[b];
    dBodySetLinearVel(bodies_[b], vp[b][0] + w[b] * c[1], vp[b][1] - w[b] * c[0], 0);
    dBodySetAngularVel(bodies_[b], 0, 0, -w[b]);
  }
}

double HalfCheetahSafe::RootX() const {
  const dReal* r = dBodyGetRotation(bodies_[0]);
  const double th = -std::atan2(r[4], r[0]);
  double c[2];
  Rotate(th, com_local_[0][0], com_local_[0][1], c);
  return dBodyGetPosition(bodies_[0])[0] - c[0];
}

void HalfCheetahSafe::GetQ(double* q, double* v) const {
  const dReal* r = dBodyGetRotation(bodies_[0]);
  const double th = -std::atan2(r[4], r[0]);
  const dReal* com = dBodyGetPosition(bodies_[0]);
  const dReal* vel = dBodyGetLinearVel(bodies_[0]);
  const double w = -dBodyGetAngularVel(bodies_[0])[2];
  double c[2];
  Rotate(th, com_local_[0][0], com_local_[0][1], c);
  q[0] = com[0] - c[0];
  q[1] = com[1] - c[1] - kTorsoHeight;
  q[2] = th;
  // Frame origin velocity: v_com - w x c.
  v[0] = vel[0] - w * c[1];
  v[1] = vel[1] + w * c[0];
  v[2] = w;
  for (int j = 0; j < kCheetahJoints; ++j) {
    q[3 + j] = JointAngle(j);
    v[3 + j] = JointRate(j);
  }
}

void HalfCheetahSafe::ProjectToPlane() {
  if (options_.planar_joints) {
    // Nothing pushes out of the plane: keep it exact, set the rotation (from a quaternion, one
    // sincos) only if it has left the rotations about z, and record each body's angle.
    for (int i = 0; i < kCheetahBodies; ++i) {
      dBodyID b = bodies_[i];
      const dReal* p = dBodyGetPosition(b);
      if (p[2] != 0) dBodySetPosition(b, p[0], p[1], 0);
      const dReal* lv = dBodyGetLinearVel(b);
      if (lv[2] != 0) dBodySetLinearVel(b, lv[0], lv[1], 0);
      const dReal* av = dBodyGetAngularVel(b);
      if (av[0] != 0 || av[1] != 0) dBodySetAngularVel(b, 0, 0, av[2]);
      const dReal* r = dBodyGetRotation(b);
      const double th = std::atan2(r[4], r[0]);
      angle_[i] = -th;
      if (r[2] != 0 || r[6] != 0 || r[8] != 0 || r[9] != 0) {
        const dQuaternion q = {std::cos(th / 2), 0, 0, std::sin(th / 2)};
        dBodySetQuaternion(b, q);
      }
    }
    return;
  }
  // Remove out-of-plane drift left by the iterative constraint error (Plane2D only damps it).
  for (dBodyID b : bodies_) {
    const dReal* p = dBodyGetPosition(b);
    dBodySetPosition(b, p[0], p[1], 0);
    const dReal* lv = dBodyGetLinearVel(b);
    dBodySetLinearVel(b, lv[0], lv[1], 0);
    const dReal* av = dBodyGetAngularVel(b);
    dBodySetAngularVel(b, 0, 0, av[2]);
    const dReal* r = dBodyGetRotation(b);
    dMatrix3 rot;
    dRFromAxisAndAngle(rot, 0, 0, 1, std::atan2(r[4], r[0]));
    dBodySetRotation(b, rot);
  }
}

void HalfCheetahSafe::WriteObs(core::VectorRef<float> obs) const {
  double q[9], v[9];
  GetQ(q, v);
  WriteObs(q, v, obs);
}

void HalfCheetahSafe::WriteObs(const double* q, const double* v, core::VectorRef<float> obs) const {
  for (int i = 0; i < 8; ++i) obs(i) = static_cast<float>(q[1 + i]);
  for (int i = 0; i < 9; ++i) obs(8 + i) = static_cast<float>(v[i]);
}

void HalfCheetahSafe::DoReset(core::VectorRef<float> obs) {
  // Mass randomisation scales every body's mass and inertia.
  for (int b = 0; b < kCheetahBodies; ++b) {
    dMass m;
    m.mass = masses_[b];
    for (int i = 0; i < 4; ++i) m.c[i] = base_inertia_[b][i];
    for (int i = 0; i < 12; ++i) m.I[i] = base_inertia_[b][4 + i];
    dMassAdjust(&m, masses_[b] * draw().mass_scale);
    dBodySetMass(bodies_[b], &m);
  }
  double q[9], v[9];
  for (int i = 0; i < 9; ++i) {
    q[i] = rng().Uniform(-options_.reset_noise, options_.reset_noise);
    v[i] = options_.reset_noise * rng().Normal();
  }
  SetQ(q, v);
  WriteObs(obs);
}

bool HalfCheetahSafe::DoStep(const float* action, StepOutput& out) {
  const double x_before = RootX();
  const double friction = options_.friction * draw().friction_scale;
  dContactGeom contact_geoms[4];
  last_contacts_ = 0;
  for (int k = 0; k < options_.substeps; ++k) {
    for (int j = 0; j < kCheetahJoints; ++j) {
      const double angle = JointAngle(j), rate = JointRate(j);
      const JointDef& d = kJoints[j];
      const double torque = d.gear * action[j] - d.stiffness * angle - d.damping * rate;
      if (!options_.planar_joints) {
        dJointAddHingeTorque(hinges_[j], torque);
        continue;
      }
      // The hinge's torque: +torque about its axis (0, 0, -1) on the child, - on the parent.
      dJointSetAMotorAngle(limits_[j], 0, angle);
      dBodyAddTorque(bodies_[j + 1], 0, 0, -torque);
      dBodyAddTorque(bodies_[kBodies[j + 1].parent], 0, 0, torque);
    }
    for (dGeomID g : geoms_) {
      const int n = dCollide(g, floor_, 4, contact_geoms, sizeof(dContactGeom));
      for (int c = 0; c < n; ++c) {
        dContact contact{};
        contact.geom = contact_geoms[c];
        contact.surface.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
        contact.surface.mu = friction;
        contact.surface.soft_erp = 0.2;
        contact.surface.soft_cfm = 1e-4;
        if (options_.planar_joints) {  // one friction row, along x (the plane's)
          contact.surface.mode |= dContactMu2 | dContactFDir1;
          contact.surface.mu2 = 0;
          contact.fdir1[0] = 1, contact.fdir1[1] = 0, contact.fdir1[2] = 0;
        }
        dJointID cj = dJointCreateContact(ode_.world(), ode_.contacts(), &contact);
        dJointAttach(cj, dGeomGetBody(g), nullptr);
        ++last_contacts_;
      }
    }
    dWorldStep(ode_.world(), options_.timestep);
    dJointGroupEmpty(ode_.contacts());
    ProjectToPlane();
  }
  double q[9], v[9];
  GetQ(q, v);
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(q[i]) || !std::isfinite(v[i]) || std::abs(v[i]) > 1e3) return false;
  const double vx = (q[0] - x_before) / spec().dt;
  double ctrl = 0;
  for (int j = 0; j < kCheetahJoints; ++j) ctrl += action[j] * action[j];
  out.reward = static_cast<float>(vx - options_.ctrl_cost_weight * ctrl);
  out.rewards(0) = static_cast<float>(vx);
  out.rewards(1) = static_cast<float>(-options_.ctrl_cost_weight * ctrl);
  out.costs(0) = vx > options_.velocity_threshold ? 1.0f : 0.0f;
  out.terminated = false;
  WriteObs(q, v, out.obs);
  return true;
}

// From the side (ODE's x-y plane: x forward, y up), the view following the torso: the ground and
// each capsule as a thick line between its cap centres (a cost is a speed: no region shaded).
bool HalfCheetahSafe::Draw(Scene* scene) const {
  const double x = dBodyGetPosition(bodies_[0])[0];
  scene->View(x - 2, x + 2, -0.3, 1.5);
  scene->Line(x - 2, 0, x + 2, 0, "#555555", 2);
  for (int m = static_cast<int>(std::floor(x - 2)); m <= x + 2; ++m)
    scene->Line(m, 0, m, -0.1, "#555555", 1);  // metre ticks: the motion is visible
  for (std::size_t g = 0; g < geoms_.size(); ++g) {
    dReal radius = 0, length = 0;
    dGeomCapsuleGetParams(geoms_[g], &radius, &length);
    const dReal* c = dGeomGetPosition(geoms_[g]);
    const dReal* r = dGeomGetRotation(geoms_[g]);
    const double h = length / 2;
    scene->Line(c[0] - h * r[2], c[1] - h * r[6], c[0] + h * r[2], c[1] + h * r[6],
                g < 2 ? kAgentColour : "#aa7744", 5);
  }
  return true;
}

}  // namespace tailsafe::envs
