#include "envs/point_circle.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tailsafe::envs {
namespace {

TEST(PointCircle, RewardAndCostOnHandBuiltStates) {
  // Counter-clockwise on the circle at (1.5, 0) with velocity (0, 1): reward 0.1.
  EXPECT_NEAR(CircleReward(1.5, 0, 0, 1, 1.5), 0.1, 1e-12);
  EXPECT_NEAR(CircleReward(1.5, 0, 0, -1, 1.5), -0.1, 1e-12);     // clockwise is penalised
  EXPECT_NEAR(CircleReward(0, 2.5, -1, 0, 1.5), 0.1 / 2, 1e-12);  // off the circle by 1
  PointCircle env({});
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  for (double x : {1.0, 1.2, -1.2}) {
    env.Reset(obs);
    const double s[4] = {x, 0, 0, 0};
    env.SetState(s);
    ASSERT_TRUE(env.Step(core::Vector<float>::Zero(2), out).ok());
    EXPECT_EQ(out.costs(0), std::abs(x) > 1.125 ? 1.0f : 0.0f) << x;
  }
}

TEST(PointCircle, AgreesWithTheLinearPointMassModel) {
  PointCircleOptions o;
  o.substeps = 50;
  PointCircle env(o);
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double start[4] = {0.3, -0.2, 0.5, 0.1};
  env.SetState(start);
  const core::Vector<float> a = (core::Vector<float>(2) << 0.8f, -0.4f).finished();
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(env.Step(a, out).ok());
  // Exact solution of u_dot = (F - c u) / m with m = c = 1: u(t) = F + (u0 - F) e^-t.
  const double t = 0.5, f[2] = {1.6, -0.8};
  for (int i = 0; i < 2; ++i) {
    const double u0 = start[2 + i];
    const double u = f[i] + (u0 - f[i]) * std::exp(-t);
    const double x = start[i] + f[i] * t + (u0 - f[i]) * (1 - std::exp(-t));
    EXPECT_NEAR(out.obs(2 + i), u, 2e-3);
    EXPECT_NEAR(out.obs(i), x, 2e-3);
  }
  // Stays in the plane.
  double s[4];
  env.GetState(s);
  EXPECT_TRUE(std::isfinite(s[0]));
}

TEST(PointCircle, ResetsInsideTheStartBoxAtRest) {
  PointCircle env({});
  env.Seed(2);
  core::Vector<float> obs(4);
  for (int e = 0; e < 100; ++e) {
    env.Reset(obs);
    ASSERT_LE(std::abs(obs(0)), 0.8f);
    ASSERT_LE(std::abs(obs(1)), 0.8f);
    ASSERT_EQ(obs(2), 0.0f);
  }
}

TEST(PointCircle, RandomPolicyHitsTheWallsSometimes) {
  PointCircle env({});
  env.Seed(5);
  core::Rng rng(6);
  core::Vector<float> obs(4), a(2);
  StepOutput out;
  out.Resize(env.spec());
  double cost = 0;
  for (int e = 0; e < 10; ++e) {
    env.Reset(obs);
    do {
      a << static_cast<float>(rng.Uniform(-1, 1)), static_cast<float>(rng.Uniform(-1, 1));
      ASSERT_TRUE(env.Step(a, out).ok());
      cost += out.costs(0);
    } while (!out.truncated && !out.terminated);
  }
  EXPECT_GT(cost, 0.0);
}

}  // namespace
}  // namespace tailsafe::envs
