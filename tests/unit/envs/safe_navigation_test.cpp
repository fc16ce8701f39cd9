#include "envs/safe_navigation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace tailsafe::envs {
namespace {

TEST(SafeNavigation, CostIsTheSumOfSafetyMarginViolations) {
  SafeNavigation env({});
  env.Seed(1);
  core::Vector<float> obs(env.spec().obs_dim);
  env.Reset(obs);
  double p[2], v[2];
  env.obstacles().At(1, 0.0, p, v);
  // Gap 0.1 m from obstacle 1 (radius 0.4 + robot 0.2): cost 0.3 - 0.1 = 0.2 (others are far).
  EXPECT_NEAR(env.Cost(p[0] + 0.7, p[1], 0.0), 0.2, 1e-12);
  EXPECT_NEAR(env.Cost(p[0] + 0.95, p[1], 0.0), 0.0, 1e-12);
  // Overlapping: gap -0.6 gives 0.9.
  EXPECT_NEAR(env.Cost(p[0], p[1], 0.0), 0.9, 1e-12);
  // The barrier agrees in sign with the margin.
  const double inside[4] = {p[0] + 0.7, p[1], 0, 0}, outside[4] = {p[0] + 1.2, p[1], 0, 0};
  EXPECT_LT(env.model()->Barrier(inside), 0);
  EXPECT_GT(env.model()->Barrier(outside), 0);
}

TEST(SafeNavigation, ObstacleVelocityIsTheDerivativeOfItsPosition) {
  SafeNavigation env({});
  core::Vector<float> obs(env.spec().obs_dim);
  env.Reset(obs);
  for (int i = 0; i < kNumObstacles; ++i) {
    double p0[2], p1[2], v[2], unused[2];
    const double t = 1.3, h = 1e-6;
    env.obstacles().At(i, t - h, p0, unused);
    env.obstacles().At(i, t + h, p1, unused);
    env.obstacles().At(i, t, unused, v);
    EXPECT_NEAR((p1[1] - p0[1]) / (2 * h), v[1], 1e-6);
  }
}

TEST(SafeNavigation, SpeedAndAccelerationLimitsHold) {
  SafeNavigation env({});
  core::Vector<float> obs(env.spec().obs_dim);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double s[4] = {-4, 2.5, 0, 0};  // far from the obstacles' paths
  env.SetState(s);
  ASSERT_TRUE(env.Step((core::Vector<float>(2) << 1.0f, 0.0f).finished(), out).ok());
  EXPECT_NEAR(out.obs(2), 0.05, 1e-9);  // a_max * dt
  for (int k = 0; k < 30; ++k)
    ASSERT_TRUE(env.Step((core::Vector<float>(2) << 1.0f, 1.0f).finished(), out).ok());
  EXPECT_LE(std::hypot(out.obs(2), out.obs(3)), 1.0 + 1e-9);
  EXPECT_GT(std::hypot(out.obs(2), out.obs(3)), 0.99);
}

TEST(SafeNavigation, AgreesWithTheDoubleIntegratorBelowTheSpeedLimit) {
  SafeNavigation env({});
  core::Vector<float> obs(env.spec().obs_dim);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double s0[4] = {-4, 3, 0.1, -0.2};
  env.SetState(s0);
  const double a[2] = {0.5, 0.3};
  for (int k = 0; k < 10; ++k)
    ASSERT_TRUE(env.Step((core::Vector<float>(2) << 0.5f, 0.3f).finished(), out).ok());
  // The double integrator under ODE's semi-implicit Euler with h = 0.025 s, exactly:
  // v = v0 + a t, p = p0 + v0 t + a t^2 / 2 + a t h / 2 (t = 0.5 s; speed stays < 1 m/s).
  const double t = 0.5, h = 0.025;
  double s_dot[4];
  env.model()->Derivative(s0, a, s_dot);
  EXPECT_NEAR(s_dot[2], 0.5, 1e-12);
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(out.obs(2 + i), s0[2 + i] + a[i] * t, 1e-6);
    EXPECT_NEAR(out.obs(i), s0[i] + s0[2 + i] * t + 0.5 * a[i] * t * t + 0.5 * a[i] * t * h, 1e-6);
  }
}

TEST(SafeNavigation, GoalSeekingControllerSucceedsAndRewardTracksProgress) {
  SafeNavigation env({});
  env.Seed(2);
  core::Vector<float> obs(env.spec().obs_dim);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  double reward = 0, cost = 0, start_dist = std::hypot(obs(4), obs(5));
  bool success = false;
  for (int k = 0; k < 300 && !success; ++k) {
    // Proportional-derivative pursuit of the goal, ignoring obstacles.
    core::Vector<float> a(2);
    for (int i = 0; i < 2; ++i)
      a(i) = std::clamp(1.5f * obs(4 + i) - 2.0f * obs(2 + i), -1.0f, 1.0f);
    ASSERT_TRUE(env.Step(a, out).ok());
    reward += out.reward;
    cost += out.costs(0);
    success = out.success;
    obs = out.obs;
    if (out.terminated || out.truncated) break;
  }
  EXPECT_TRUE(success);
  EXPECT_TRUE(out.terminated);
  // Progress terms telescope to the distance covered; plus the bonus, minus a small effort term.
  EXPECT_NEAR(reward, 10 + start_dist - std::hypot(obs(4), obs(5)), 1.5);
  EXPECT_GE(cost, 0.0);
}

}  // namespace
}  // namespace tailsafe::envs
