#include "envs/half_cheetah.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/rng.h"

namespace tailsafe::envs {
namespace {

// The XML's joint ranges [rad].
constexpr double kLo[6] = {-0.52, -0.785, -0.4, -1.0, -1.2, -0.5};
constexpr double kHi[6] = {1.05, 0.785, 0.785, 0.7, 0.87, 0.5};

TEST(HalfCheetahSafe, MassesSumToTheModelsFourteenKilograms) {
  HalfCheetahSafe env({});
  EXPECT_NEAR(env.TotalMass(), 14.0, 1e-9);
}

TEST(HalfCheetahSafe, GeneralisedCoordinatesRoundTrip) {
  HalfCheetahSafe env({});
  core::Vector<float> obs(17);
  env.Reset(obs);
  const double q[9] = {0.3, 0.05, 0.2, 0.4, -0.3, 0.2, -0.5, 0.6, -0.2};
  const double v[9] = {1.0, -0.5, 0.7, 2.0, -1.0, 0.5, -3.0, 1.5, 0.8};
  env.SetQ(q, v);
  double q2[9], v2[9];
  env.GetQ(q2, v2);
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(q2[i], q[i], 1e-9) << "q " << i;
    EXPECT_NEAR(v2[i], v[i], 1e-9) << "v " << i;
  }
}

TEST(HalfCheetahSafe, StandsStillUnderGravityWithinJointLimits) {
  HalfCheetahSafe env({});
  env.Seed(1);
  core::Vector<float> obs(17);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  for (int k = 0; k < 200; ++k) ASSERT_TRUE(env.Step(core::Vector<float>::Zero(6), out).ok());
  EXPECT_FALSE(out.unstable);
  EXPECT_GT(env.contacts(), 0);  // resting on the floor
  double q[9], v[9];
  env.GetQ(q, v);
  // The torso rests above the floor (the legs hold it up), nearly at rest.
  EXPECT_GT(q[1] + 0.7, 0.2);
  EXPECT_LT(std::abs(v[0]), 0.05);
  for (int j = 0; j < 6; ++j) {
    EXPECT_GE(q[3 + j], kLo[j] - 0.05) << j;
    EXPECT_LE(q[3 + j], kHi[j] + 0.05) << j;
  }
}

TEST(HalfCheetahSafe, FallsFreelyWhenDroppedFromHigh) {
  HalfCheetahSafe env({});
  core::Vector<float> obs(17);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double q[9] = {0, 5.0, 0, 0, 0, 0, 0, 0, 0}, v[9] = {};
  env.SetQ(q, v);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(6), out).ok());
  double q2[9], v2[9];
  env.GetQ(q2, v2);
  // 5 semi-implicit Euler steps of 10 ms: v = -g t, z drop = g h^2 (1 + ... + 5).
  EXPECT_NEAR(v2[1], -9.81 * 0.05, 1e-6);
  EXPECT_NEAR(q2[1], 5.0 - 9.81 * 1e-4 * 15, 1e-6);
}

// One step from a pose in the air, gliding forward at 1 m/s.
StepOutput GlideStep(const HalfCheetahOptions& o, float action) {
  HalfCheetahSafe env(o);
  core::Vector<float> obs(17);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double q[9] = {0, 3.0, 0, 0, 0, 0, 0, 0, 0}, v[9] = {1.0, 0, 0, 0, 0, 0, 0, 0, 0};
  env.SetQ(q, v);
  EXPECT_TRUE(env.Step(core::Vector<float>::Constant(6, action), out).ok());
  return out;
}

TEST(HalfCheetahSafe, RewardIsForwardVelocityMinusControlCostAndCostTracksTheThreshold) {
  HalfCheetahOptions o;
  o.velocity_threshold = 0.5;
  // No torque: the torso glides at 1 m/s; reward = v_x, cost 1 above the threshold.
  const StepOutput glide = GlideStep(o, 0.0f);
  EXPECT_NEAR(glide.reward, 1.0, 1e-9);
  EXPECT_EQ(glide.costs(0), 1.0f);
  o.velocity_threshold = 1.5;
  EXPECT_EQ(GlideStep(o, 0.0f).costs(0), 0.0f);
  // The control cost is 0.1 |a|^2 = 0.1 * 6 * 0.25, whatever the torques did to v_x.
  HalfCheetahOptions no_ctrl = o;
  no_ctrl.ctrl_cost_weight = 0;
  EXPECT_NEAR(GlideStep(no_ctrl, 0.5f).reward - GlideStep(o, 0.5f).reward, 0.15, 1e-6);
}

TEST(HalfCheetahSafe, RandomActionsNeverBlowUp) {
  for (const bool planar : {false, true}) {
    HalfCheetahOptions o;
    o.planar_joints = planar;
    HalfCheetahSafe env(o);
    env.Seed(3);
    core::Rng rng(4);
    core::Vector<float> obs(17), a(6);
    StepOutput out;
    out.Resize(env.spec());
    env.Reset(obs);
    for (int k = 0; k < 1000; ++k) {
      for (int j = 0; j < 6; ++j) a(j) = static_cast<float>(rng.Uniform(-1, 1));
      ASSERT_TRUE(env.Step(a, out).ok());
      ASSERT_FALSE(out.unstable) << k << (planar ? " planar" : "");
    }
    EXPECT_TRUE(out.truncated);
    EXPECT_EQ(env.instabilities(), 0);
  }
}

// planar_joints is the same motion (envs/half_cheetah.h): both formulations follow one random
// action sequence through contacts and joint stops, step by step, from the same reset.
TEST(HalfCheetahSafe, PlanarJointsFollowTheHingeModel) {
  HalfCheetahOptions planar;
  planar.planar_joints = true;
  HalfCheetahSafe hinge_env({}), planar_env(planar);
  hinge_env.Seed(3);
  planar_env.Seed(3);
  core::Vector<float> obs_h(17), obs_p(17), a(6);
  StepOutput out_h, out_p;
  out_h.Resize(hinge_env.spec());
  out_p.Resize(planar_env.spec());
  hinge_env.Reset(obs_h);
  planar_env.Reset(obs_p);
  core::Rng rng(4);
  int at_stop = 0, in_contact = 0;
  double worst = 0;
  for (int k = 0; k < 200; ++k) {
    for (int j = 0; j < 6; ++j) a(j) = static_cast<float>(rng.Uniform(-1, 1));
    ASSERT_TRUE(hinge_env.Step(a, out_h).ok());
    ASSERT_TRUE(planar_env.Step(a, out_p).ok());
    double qh[9], vh[9], qp[9], vp[9];
    hinge_env.GetQ(qh, vh);
    planar_env.GetQ(qp, vp);
    for (int i = 0; i < 9; ++i)
      worst = std::max({worst, std::abs(qh[i] - qp[i]), std::abs(vh[i] - vp[i])});
    ASSERT_LT(worst, 1e-6) << "step " << k;
    ASSERT_NEAR(out_h.reward, out_p.reward, 1e-5) << k;
    ASSERT_EQ(hinge_env.contacts(), planar_env.contacts()) << k;
    in_contact += hinge_env.contacts() > 0;
    for (int j = 0; j < 6; ++j) at_stop += qh[3 + j] < kLo[j] + 0.02 || qh[3 + j] > kHi[j] - 0.02;
  }
  // The sequence exercised what differs between the two: contacts and the stops.
  EXPECT_GT(in_contact, 100);
  EXPECT_GT(at_stop, 50);
}

}  // namespace
}  // namespace tailsafe::envs
