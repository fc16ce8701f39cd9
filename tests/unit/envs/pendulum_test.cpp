#include "envs/pendulum.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tailsafe::envs {
namespace {

TEST(Pendulum, OneStepMatchesPendulumV1ByHand) {
  Pendulum env({});
  core::Vector<float> obs(3);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  env.SetState(1.0, 0.5);
  ASSERT_TRUE(env.Step(core::Vector<float>::Constant(1, 1.5f), out).ok());
  // theta_dot' = 0.5 + (15 sin 1 + 3 * 1.5) * 0.05 ; theta' = 1 + 0.05 theta_dot'
  const double w = 0.5 + (15 * std::sin(1.0) + 4.5) * 0.05, th = 1 + 0.05 * w;
  EXPECT_NEAR(out.obs(0), std::cos(th), 1e-6);
  EXPECT_NEAR(out.obs(1), std::sin(th), 1e-6);
  EXPECT_NEAR(out.obs(2), w, 1e-6);
  EXPECT_NEAR(out.reward, -(1.0 + 0.1 * 0.25 + 0.001 * 2.25), 1e-6);
  EXPECT_EQ(out.costs(0), 0.0f);  // the angle cost is off by default
}

TEST(Pendulum, ClipsTorqueAndSpeedAndNormalisesTheAngle) {
  Pendulum env({});
  core::Vector<float> obs(3);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  env.SetState(3.0, 7.9);
  ASSERT_TRUE(env.Step(core::Vector<float>::Constant(1, 100.0f), out).ok());
  EXPECT_FLOAT_EQ(out.obs(2), 8.0f);
  // Reward uses the normalised angle: 2 pi + 0.1 is 0.1 away from upright.
  env.Reset(obs);
  env.SetState(2 * M_PI + 0.1, 0.0);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_NEAR(out.reward, -0.01, 1e-6);
  EXPECT_NEAR(AngleNormalize(-M_PI - 0.1), M_PI - 0.1, 1e-12);
  EXPECT_NEAR(AngleNormalize(7.0), 7.0 - 2 * M_PI, 1e-12);
}

TEST(Pendulum, AngleCostWhenEnabled) {
  PendulumOptions o;
  o.cost_angle_limit = 0.5;
  Pendulum env(o);
  core::Vector<float> obs(3);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  env.SetState(0.6, 0.0);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_EQ(out.costs(0), 1.0f);
  env.Reset(obs);
  env.SetState(-0.4, 0.0);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_EQ(out.costs(0), 0.0f);
}

TEST(Pendulum, EpisodesAre200StepsAndResetsAreInRange) {
  Pendulum env({});
  env.Seed(4);
  core::Vector<float> obs(3);
  StepOutput out;
  out.Resize(env.spec());
  for (int e = 0; e < 50; ++e) {
    env.Reset(obs);
    double s[2];
    env.GetState(s);
    ASSERT_LE(std::abs(s[0]), M_PI);
    ASSERT_LE(std::abs(s[1]), 1.0);
  }
  int steps = 0;
  do {
    ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
    ++steps;
  } while (!out.truncated && !out.terminated);
  EXPECT_EQ(steps, 200);
  EXPECT_TRUE(out.truncated);
}

TEST(PendulumModel, MatchesTheUpdateToFirstOrder) {
  const PendulumModel m(10.0, 1.0, 1.0);
  const double s[2] = {0.7, -0.3}, u = 1.2;
  double f[2];
  m.Derivative(s, &u, f);
  EXPECT_NEAR(f[0], -0.3, 1e-12);
  EXPECT_NEAR(f[1], 15 * std::sin(0.7) + 3 * 1.2, 1e-12);
}

}  // namespace
}  // namespace tailsafe::envs
