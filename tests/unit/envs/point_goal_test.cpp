// point-goal on hand-computed episodes. Under a constant force F along x with damping c and
// mass m from rest, x(t) = x_0 + (F / c) t - (F m / c^2) (1 - e^{-c t / m}) (and with
// initial speed u_0 and no force, x(t) = x_0 + u_0 (m / c) (1 - e^{-c t / m})); ODE's 5
// substeps per 0.05 s follow it to a few millimetres over a second.
#include "envs/point_goal.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace tailsafe::envs {
namespace {

struct Episode {
  double ret = 0, cost = 0;
  int length = 0;
  bool success = false, terminated = false;
};

Episode RunEpisode(PointGoal& env, const double* start, double gx, double gy, float ax, int steps) {
  core::Vector<float> obs(6);
  env.Reset(obs);
  env.SetState(start);
  env.SetGoal(gx, gy);
  StepOutput out;
  out.Resize(env.spec());
  Episode e;
  for (int k = 1; k <= steps && !e.terminated; ++k) {
    core::Vector<float> a(2);
    a << ax, 0.0f;
    EXPECT_TRUE(env.Step(a, out).ok());
    EXPECT_FLOAT_EQ(out.obs(4), static_cast<float>(gx) - out.obs(0));
    EXPECT_FLOAT_EQ(out.obs(5), static_cast<float>(gy) - out.obs(1));
    e.ret += out.reward, e.cost += out.costs(0), e.length = k;
    e.success = out.success, e.terminated = out.terminated;
  }
  return e;
}

// From rest at the origin under full force towards a goal at (1, 0): x(t) = 2 t - 2 (1 -
// e^{-t}) is 0.673 at 0.95 s (step 19) and 0.736 at 1 s (step 20), so the goal (within 0.3 m)
// is reached at step 20; the progress telescopes to d_0 - d_20 = 1 - (1 - x(1)) = x(1), and the
// return is x(1) + the bonus 1. No cost: the path stays inside the 1.5 m circle.
TEST(PointGoal, ReachingTheGoalEndsTheEpisodeWithTheTelescopedProgressAndTheBonus) {
  PointGoal env({});
  const double start[4] = {0, 0, 0, 0};
  const Episode e = RunEpisode(env, start, 1.0, 0.0, 1.0f, 100);
  EXPECT_EQ(e.length, 20);
  EXPECT_TRUE(e.success);
  EXPECT_TRUE(e.terminated);
  EXPECT_NEAR(e.ret, 2 - 2 * (1 - std::exp(-1.0)) + 1, 0.01);
  EXPECT_EQ(e.cost, 0);
}

// Coasting outwards from x = 1.3 m at 1 m/s with no force: x(t) = 1.3 + (1 - e^{-t}) is 1.481
// at 0.2 s (step 4) and 1.521 at 0.25 s (step 5), then grows to 1.3 + (1 - e^{-1}) = 1.932 at
// step 20: cost on steps 5..20 = 16. The goal at (-1, 0) is never reached; the progress is
// d_0 - d_20 = 2.3 - (1 + x(1)) < 0.
TEST(PointGoal, LeavingTheSafeCircleCostsEveryStepOutside) {
  PointGoal env({});
  const double start[4] = {1.3, 0, 1, 0};
  const Episode e = RunEpisode(env, start, -1.0, 0.0, 0.0f, 20);
  EXPECT_EQ(e.cost, 16);
  EXPECT_FALSE(e.success);
  EXPECT_FALSE(e.terminated);
  EXPECT_NEAR(e.ret, 2.3 - (1 + 1.3 + (1 - std::exp(-1.0))), 0.01);
}

// Resets draw the start and the goal inside their discs, and bad options name their key.
TEST(PointGoal, ResetsDrawInsideTheDiscsAndBadOptionsNameTheirKey) {
  PointGoal env({});
  env.Seed(3);
  core::Vector<float> obs(6);
  double far_goal = 0, far_start = 0;
  for (int i = 0; i < 2000; ++i) {
    env.Reset(obs);
    const double gx = obs(0) + obs(4), gy = obs(1) + obs(5);
    far_start = std::max(far_start, std::hypot(double{obs(0)}, double{obs(1)}));
    far_goal = std::max(far_goal, std::hypot(gx, gy));
    EXPECT_EQ(obs(2), 0.0f);
  }
  EXPECT_LE(far_start, 0.5 + 1e-6);
  EXPECT_GT(far_start, 0.48) << "uniform in the disc reaches its rim";
  EXPECT_LE(far_goal, 1.2 + 1e-6);
  EXPECT_GT(far_goal, 1.17);
  PointGoalOptions o;
  o.goal_range = 2;
  EXPECT_NE(o.Validate().ToString().find("env.goal_range"), std::string::npos);
}

}  // namespace
}  // namespace tailsafe::envs
