// Reward channels (issue 15): the known-answer multi-objective tasks and the channels of the
// physics tasks.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "core/rng.h"
#include "envs/deep_sea_treasure.h"
#include "envs/drone_landing.h"
#include "envs/front_bandit.h"
#include "envs/half_cheetah.h"
#include "envs/point_circle.h"
#include "envs/safe_navigation.h"
#include "envs/weight_conditioned.h"

namespace tailsafe::envs {
namespace {

// Runs the actions from the start; returns the summed channels and whether the episode ended.
struct Outcome {
  double treasure = 0, time = 0, scalar = 0;
  bool terminated = false, truncated = false;
};
Outcome Play(DeepSeaTreasure& env, const std::vector<int>& actions) {
  core::Vector<float> obs(2);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  Outcome o;
  for (int a : actions) {
    EXPECT_TRUE(env.Step(core::Vector<float>::Constant(1, static_cast<float>(a)), out).ok());
    o.treasure += out.rewards(0);
    o.time += out.rewards(1);
    o.scalar += out.reward;
    o.terminated = out.terminated;
    o.truncated = out.truncated;
    if (out.terminated || out.truncated) break;
  }
  return o;
}

TEST(DeepSeaTreasure, FastestPathsTraceTheTrueFront) {
  // Vamplew et al. 2011: the fastest path to treasure j goes right j times and down d_j times;
  // minimal times 1, 3, 5, 7, 8, 9, 13, 14, 17, 19.
  const int times[] = {1, 3, 5, 7, 8, 9, 13, 14, 17, 19};
  const double concave[] = {1, 2, 3, 5, 8, 16, 24, 50, 74, 124};
  const double convex[] = {0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7};
  for (bool is_convex : {false, true}) {
    DeepSeaTreasureOptions o;
    o.convex = is_convex;
    DeepSeaTreasure env(o);
    for (int j = 0; j < 10; ++j) {
      std::vector<int> path(j, 3);
      path.insert(path.end(), DeepSeaTreasure::kDepth[j], 1);
      const Outcome out = Play(env, path);
      EXPECT_TRUE(out.terminated) << j;
      EXPECT_FLOAT_EQ(out.treasure, is_convex ? convex[j] : concave[j]) << j;
      EXPECT_EQ(out.time, -times[j]) << j;
      EXPECT_FLOAT_EQ(out.scalar, out.treasure + out.time) << j;
    }
  }
}

TEST(DeepSeaTreasure, WallsFloorAndTimeLimit) {
  DeepSeaTreasure env({});
  // Up and left at the start leave the submarine in place (and cost time).
  Outcome o = Play(env, {0, 2});
  EXPECT_FALSE(o.terminated);
  EXPECT_EQ(env.row(), 0);
  EXPECT_EQ(env.col(), 0);
  EXPECT_EQ(o.time, -2);
  // The sea floor: at row 6 of column 6 (its treasure lies at depth 7), column 5's floor
  // starts below depth 4, so moving left is blocked; one more step down finds treasure 24.
  std::vector<int> path(6, 3);
  path.insert(path.end(), 6, 1);
  path.push_back(2);
  o = Play(env, path);
  EXPECT_FALSE(o.terminated);
  EXPECT_EQ(env.row(), 6);
  EXPECT_EQ(env.col(), 6);
  path.push_back(1);
  o = Play(env, path);
  EXPECT_TRUE(o.terminated);
  EXPECT_EQ(o.treasure, 24);
  EXPECT_EQ(o.time, -14);
  // Right to the last column and off the grid: stays at column 9.
  DeepSeaTreasureOptions limited;
  limited.max_steps = 12;
  DeepSeaTreasure short_env(limited);
  o = Play(short_env, std::vector<int>(12, 3));
  EXPECT_EQ(short_env.col(), 9);
  EXPECT_TRUE(o.truncated);
  EXPECT_FALSE(o.terminated);
  EXPECT_EQ(o.time, -12);
  EXPECT_EQ(o.treasure, 0);
}

TEST(FrontBandit, EveryActionLiesOnTheClosedFormFront) {
  for (double p : {0.5, 1.0, 2.0, 4.0}) {
    FrontBanditOptions o;
    o.front_shape = p;
    FrontBandit env(o);
    core::Vector<float> obs(1);
    StepOutput out;
    out.Resize(env.spec());
    core::Rng rng(3);
    for (int i = 0; i < 200; ++i) {
      env.Reset(obs);
      const float a = static_cast<float>(rng.Uniform(-1, 1));
      ASSERT_TRUE(env.Step(core::Vector<float>::Constant(1, a), out).ok());
      EXPECT_TRUE(out.terminated);
      EXPECT_NEAR(std::pow(out.rewards(0), p) + std::pow(out.rewards(1), p), 1.0, 1e-5) << p;
      EXPECT_FLOAT_EQ(out.reward, out.rewards(0) + out.rewards(1));
    }
    double r1, r2;
    FrontBandit::Rewards(-1, p, &r1, &r2);
    EXPECT_DOUBLE_EQ(r1, 1);
    EXPECT_DOUBLE_EQ(r2, 0);
    FrontBandit::Rewards(1, p, &r1, &r2);
    EXPECT_NEAR(r1, 0, 1e-7);  // cos(pi / 2) is 6e-17 in double, 8e-9 to the power 1/2
    EXPECT_DOUBLE_EQ(r2, 1);
    // The area under the front by the trapezoid rule over a fine sweep of actions against the
    // closed form Gamma(1 + 1/p)^2 / Gamma(1 + 2/p).
    double area = 0, x0, y0;
    FrontBandit::Rewards(-1, p, &x0, &y0);
    for (int k = 1; k <= 200000; ++k) {
      double x, y;
      FrontBandit::Rewards(-1 + 2.0 * k / 200000, p, &x, &y);
      area += (x0 - x) * (y0 + y) / 2;
      x0 = x, y0 = y;
    }
    const double exact = std::pow(std::tgamma(1 + 1 / p), 2) / std::tgamma(1 + 2 / p);
    EXPECT_NEAR(area, exact, 1e-6) << p;
  }
}

TEST(FrontBandit, LinearScalarisationOptimumIsTheClosedForm) {
  // For p > 1: tan(pi theta / 2) = (w2 / w1)^(1 / (2 - 2/p)); a grid search over the actions.
  for (double p : {2.0, 4.0})
    for (double w1 : {0.2, 0.5, 0.7}) {
      const double w2 = 1 - w1;
      double best = -1, best_a = 0;
      for (int k = 0; k <= 200000; ++k) {
        const double a = -1 + 2.0 * k / 200000;
        double r1, r2;
        FrontBandit::Rewards(a, p, &r1, &r2);
        if (w1 * r1 + w2 * r2 > best) best = w1 * r1 + w2 * r2, best_a = a;
      }
      const double phi = std::atan(std::pow(w2 / w1, 1 / (2 - 2 / p)));
      EXPECT_NEAR(best_a, 4 * phi / M_PI - 1, 1e-4) << "p " << p << " w1 " << w1;
    }
}

// The physics tasks' channels: how each adds up to the scalar reward (env.h's contract).
template <typename Task, typename Options>
void CheckChannels(const char* name, int num_rewards, bool scalar_is_sum) {
  Task env(Options{});
  ASSERT_EQ(env.spec().num_rewards(), num_rewards) << name;
  env.Seed(11);
  core::Rng rng(12);
  core::Vector<float> obs(env.spec().obs_dim), a(env.spec().act_dim);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  for (int t = 0; t < 300; ++t) {
    for (int i = 0; i < a.size(); ++i)
      a(i) = static_cast<float>(rng.Uniform(env.spec().act_low(i), env.spec().act_high(i)));
    ASSERT_TRUE(env.Step(a, out).ok());
    if (scalar_is_sum) {
      EXPECT_NEAR(out.reward, out.rewards.sum(), 1e-5 * (1 + std::abs(out.reward))) << name;
    }
    if (out.terminated || out.truncated) env.Reset(obs);
  }
}

TEST(RewardChannels, PhysicsTasksAddUpToTheirScalarReward) {
  CheckChannels<HalfCheetahSafe, HalfCheetahOptions>("half-cheetah-safe", 2, true);
  CheckChannels<DroneLanding, DroneLandingOptions>("drone-landing", 2, true);
  CheckChannels<PointCircle, PointCircleOptions>("point-circle", 2, false);
  CheckChannels<SafeNavigation, SafeNavigationOptions>("safe-navigation", 3, false);
}

TEST(RewardChannels, PointCircleDistanceAndSafeNavigationComfort) {
  {
    PointCircle env({});
    env.Seed(2);
    core::Vector<float> obs(4), a(2);
    StepOutput out;
    out.Resize(env.spec());
    env.Reset(obs);
    for (int t = 0; t < 50; ++t) {
      a << 0.8f, -0.3f;
      const core::Vector<float> before = obs;
      ASSERT_TRUE(env.Step(a, out).ok());
      EXPECT_FLOAT_EQ(out.rewards(0), out.reward);
      EXPECT_NEAR(out.rewards(1), std::hypot(out.obs(0) - before(0), out.obs(1) - before(1)), 1e-5);
      obs = out.obs;
    }
  }
  SafeNavigation env({});
  env.Seed(2);
  core::Vector<float> obs(env.spec().obs_dim), a(2);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const float actions[3][2] = {{0.5f, 0.0f}, {0.5f, 0.0f}, {-0.5f, 1.0f}};
  const float comfort[3] = {-0.25f, 0.0f, -2.0f};  // -|a_t - a_{t-1}|^2 from a_{-1} = 0
  for (int t = 0; t < 3; ++t) {
    a << actions[t][0], actions[t][1];
    ASSERT_TRUE(env.Step(a, out).ok());
    EXPECT_FLOAT_EQ(out.rewards(1), comfort[t]) << t;
    EXPECT_NEAR(out.reward, out.rewards(0) + out.rewards(2), 1e-6) << t;
  }
}

// The weight-conditioned wrapper: the weights after the observation, on the simplex; the scalar
// reward w . r with the channels unchanged; fixed weights stay put.
TEST(WeightConditioned, AppendsTheWeightsAndScalarisesTheReward) {
  WeightConditioned env(std::make_unique<FrontBandit>(FrontBanditOptions{}), {});
  env.Seed(3);
  ASSERT_EQ(env.spec().obs_dim, 3);
  core::Vector<float> obs(3), a(1);
  StepOutput out;
  out.Resize(env.spec());
  core::Rng actions(4);
  double sum_w1 = 0;
  const int n = 20000;
  double sum_sq = 0;
  for (int i = 0; i < n; ++i) {
    env.Reset(obs);
    EXPECT_EQ(obs(0), 1.0f);
    EXPECT_GE(obs(1), 0.0f);
    EXPECT_NEAR(obs(1) + obs(2), 1.0, 1e-6);
    a(0) = static_cast<float>(actions.Uniform(-1, 1));
    ASSERT_TRUE(env.Step(a, out).ok());
    double r1, r2;
    FrontBandit::Rewards(a(0), 2, &r1, &r2);
    EXPECT_FLOAT_EQ(out.rewards(0), static_cast<float>(r1));
    EXPECT_FLOAT_EQ(out.rewards(1), static_cast<float>(r2));
    EXPECT_NEAR(out.reward, obs(1) * r1 + obs(2) * r2, 1e-6);
    EXPECT_EQ(env.step_weights()(0), obs(1));
    EXPECT_TRUE(out.terminated);
    sum_w1 += obs(1);
    sum_sq += obs(1) * obs(1);
  }
  // Two channels: w1 ~ U(0, 1), mean 1/2 and variance 1/12 (5 standard errors).
  const double mean = sum_w1 / n, var = sum_sq / n - mean * mean;
  EXPECT_NEAR(mean, 0.5, 5 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(var, 1.0 / 12, 5 * std::sqrt(1.0 / 180 / n));  // Var (U - 1/2)^2 = 1/180
  WeightConditioned fixed(std::make_unique<FrontBandit>(FrontBanditOptions{}), {0.3, 0.7});
  for (int i = 0; i < 3; ++i) {
    fixed.Reset(obs);
    EXPECT_FLOAT_EQ(obs(1), 0.3f);
    EXPECT_FLOAT_EQ(obs(2), 0.7f);
    ASSERT_TRUE(fixed.Step(a, out).ok());
  }
}

// Three channels: w1 ~ Beta(1, 2) on the simplex, mean 1/3, P(w1 > 1/2) = 1/4.
TEST(WeightConditioned, ThreeChannelWeightsAreUniformOnTheSimplex) {
  core::Rng rng(8);
  core::Vector<float> w(3);
  const int n = 40000;
  double mean = 0, above = 0;
  for (int i = 0; i < n; ++i) {
    SampleSimplex(rng, w);
    EXPECT_NEAR(w.sum(), 1.0, 1e-6);
    mean += w(0) / n;
    above += (w(0) > 0.5) / static_cast<double>(n);
  }
  EXPECT_NEAR(mean, 1.0 / 3, 5 * std::sqrt(1.0 / 18 / n));  // var Beta(1, 2) = 1/18
  EXPECT_NEAR(above, 0.25, 5 * std::sqrt(0.25 * 0.75 / n));
}

}  // namespace
}  // namespace tailsafe::envs
