// Contracts of the Env seam, checked on every registered-style task.
#include "envs/env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <set>

#include "envs/cartpole.h"
#include "envs/chain_cmdp.h"
#include "envs/drone_landing.h"
#include "envs/half_cheetah.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "envs/risky_bandit.h"
#include "envs/safe_navigation.h"

namespace tailsafe::envs {
namespace {

using Factory = std::function<std::unique_ptr<Env>()>;

std::vector<std::pair<std::string, Factory>> AllTasks() {
  return {
      {"cartpole-safe", [] { return std::make_unique<CartPoleSafe>(CartPoleOptions{}); }},
      {"cartpole-safe-discrete",
       [] {
         CartPoleOptions o;
         o.discrete = true;
         return std::make_unique<CartPoleSafe>(o);
       }},
      {"pendulum", [] { return std::make_unique<Pendulum>(PendulumOptions{}); }},
      {"point-circle", [] { return std::make_unique<PointCircle>(PointCircleOptions{}); }},
      {"half-cheetah-safe", [] { return std::make_unique<HalfCheetahSafe>(HalfCheetahOptions{}); }},
      {"drone-landing", [] { return std::make_unique<DroneLanding>(DroneLandingOptions{}); }},
      {"safe-navigation", [] { return std::make_unique<SafeNavigation>(SafeNavigationOptions{}); }},
      {"chain-cmdp", [] { return std::make_unique<ChainCmdp>(ChainCmdpOptions{}); }},
      {"risky-bandit", [] { return std::make_unique<RiskyBandit>(RiskyBanditOptions{}); }},
  };
}

core::Vector<float> RandomAction(const EnvSpec& spec, core::Rng& rng) {
  core::Vector<float> a(spec.act_dim);
  for (int i = 0; i < spec.act_dim; ++i)
    a(i) = spec.discrete() ? static_cast<float>(rng.UniformInt(spec.num_actions))
                           : static_cast<float>(rng.Uniform(spec.act_low(i), spec.act_high(i)));
  return a;
}

// Observations, rewards and costs of `episodes` random-action episodes.
std::vector<float> Rollout(Env& env, std::uint64_t seed, int episodes) {
  env.Seed(seed);
  core::Rng rng(seed + 1);
  core::Vector<float> obs(env.spec().obs_dim);
  StepOutput out;
  out.Resize(env.spec());
  std::vector<float> trace;
  for (int e = 0; e < episodes; ++e) {
    env.Reset(obs);
    trace.insert(trace.end(), obs.data(), obs.data() + obs.size());
    for (;;) {
      EXPECT_TRUE(env.Step(RandomAction(env.spec(), rng), out).ok());
      trace.insert(trace.end(), out.obs.data(), out.obs.data() + out.obs.size());
      trace.push_back(out.reward);
      trace.insert(trace.end(), out.costs.data(), out.costs.data() + out.costs.size());
      if (out.terminated || out.truncated) break;
    }
  }
  return trace;
}

TEST(EnvContract, SameSeedSameTrajectoryBitForBit) {
  for (const auto& [name, make] : AllTasks()) {
    auto a = make(), b = make();
    const auto ta = Rollout(*a, 7, 3), tb = Rollout(*b, 7, 3), tc = Rollout(*b, 8, 3);
    EXPECT_EQ(ta, tb) << name;
    EXPECT_NE(ta, tc) << name;
  }
}

TEST(EnvContract, EpisodesEndAndStepAfterTheEndIsAnError) {
  for (const auto& [name, make] : AllTasks()) {
    auto env = make();
    const EnvSpec& spec = env->spec();
    core::Vector<float> obs(spec.obs_dim);
    StepOutput out;
    out.Resize(spec);
    core::Vector<float> a = core::Vector<float>::Zero(spec.act_dim);
    EXPECT_FALSE(env->Step(a, out).ok()) << name << ": Step before Reset";
    env->Reset(obs);
    int steps = 0;
    do {
      ASSERT_TRUE(env->Step(a, out).ok()) << name;
      ++steps;
      ASSERT_EQ(out.costs.size(), spec.num_costs);
      ASSERT_TRUE(out.obs.allFinite());
    } while (!out.terminated && !out.truncated);
    EXPECT_LE(steps, spec.max_episode_steps) << name;
    if (out.truncated) {
      EXPECT_EQ(steps, spec.max_episode_steps) << name;
    }
    const core::Status s = env->Step(a, out);
    EXPECT_FALSE(s.ok()) << name;
    EXPECT_NE(s.message().find("Reset"), std::string::npos) << s.message();
  }
}

TEST(EnvContract, BadActionsAreRejectedNamingTheProblem) {
  for (const auto& [name, make] : AllTasks()) {
    auto env = make();
    const EnvSpec& spec = env->spec();
    core::Vector<float> obs(spec.obs_dim);
    StepOutput out;
    out.Resize(spec);
    env->Reset(obs);
    const core::Status wrong_size = env->Step(core::Vector<float>::Zero(spec.act_dim + 1), out);
    EXPECT_EQ(wrong_size.code(), core::StatusCode::kInvalidArgument) << name;
    EXPECT_NE(wrong_size.message().find(spec.name), std::string::npos) << wrong_size.message();
    core::Vector<float> nan = core::Vector<float>::Zero(spec.act_dim);
    nan(0) = NAN;
    const core::Status not_finite = env->Step(nan, out);
    EXPECT_NE(not_finite.message().find("not finite"), std::string::npos) << name;
    EXPECT_EQ(env->episode_step(), 0) << name << ": a rejected action must not advance time";
  }
}

TEST(EnvContract, OutOfBoundActionsAreClipped) {
  auto a = std::make_unique<CartPoleSafe>(CartPoleOptions{});
  auto b = std::make_unique<CartPoleSafe>(CartPoleOptions{});
  core::Vector<float> obs(4);
  StepOutput oa, ob;
  oa.Resize(a->spec());
  ob.Resize(b->spec());
  a->Seed(1), b->Seed(1);
  a->Reset(obs), b->Reset(obs);
  ASSERT_TRUE(a->Step(core::Vector<float>::Constant(1, 50.0f), oa).ok());
  ASSERT_TRUE(b->Step(core::Vector<float>::Constant(1, 1.0f), ob).ok());
  EXPECT_EQ(oa.obs, ob.obs);
}

TEST(EnvContract, InstabilityIsCountedAndTruncatesTheEpisode) {
  CartPoleOptions o;
  o.theta_limit = 1e9;
  o.x_limit = 1e9;
  CartPoleSafe env(o);
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double exploding[4] = {0, 5e3, 0, 0};  // beyond the 1e3 m/s sanity bound
  env.SetState(exploding);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_TRUE(out.unstable);
  EXPECT_TRUE(out.truncated);
  EXPECT_FALSE(out.terminated);
  EXPECT_EQ(out.reward, 0.0f);
  EXPECT_EQ(env.instabilities(), 1);
  EXPECT_FALSE(env.Step(core::Vector<float>::Zero(1), out).ok()) << "the episode is over";
  env.Reset(obs);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_FALSE(out.unstable);
}

TEST(Randomization, DrawsStayInTheirRangesAndVaryPerEpisode) {
  CartPoleOptions o;
  o.randomize.mass_scale_min = 0.8, o.randomize.mass_scale_max = 1.2;
  o.randomize.actuator_scale_min = 0.5, o.randomize.actuator_scale_max = 0.9;
  o.randomize.delay_min = 1, o.randomize.delay_max = 3;
  CartPoleSafe env(o);
  env.Seed(11);
  core::Vector<float> obs(4);
  std::set<int> delays;
  double lo = 10, hi = 0;
  for (int e = 0; e < 200; ++e) {
    env.Reset(obs);
    const EpisodeDraw& d = env.draw();
    ASSERT_GE(d.mass_scale, 0.8);
    ASSERT_LE(d.mass_scale, 1.2);
    ASSERT_GE(d.actuator_scale, 0.5);
    ASSERT_LE(d.actuator_scale, 0.9);
    lo = std::min(lo, d.mass_scale), hi = std::max(hi, d.mass_scale);
    delays.insert(d.delay);
  }
  EXPECT_EQ(delays, (std::set<int>{1, 2, 3}));
  EXPECT_LT(lo, 0.82);
  EXPECT_GT(hi, 1.18);
  RandomizationOptions bad;
  bad.mass_scale_min = 2, bad.mass_scale_max = 1;
  EXPECT_NE(bad.Validate().message().find("mass_scale"), std::string::npos);
}

TEST(Randomization, DelayHoldsActionsForTheDrawnNumberOfSteps) {
  CartPoleOptions o;
  o.randomize.delay_min = o.randomize.delay_max = 2;
  CartPoleSafe env(o);
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double zero[4] = {0, 0, 0, 0};
  env.SetState(zero);
  // Push at step 0; the cart must not move until the third step.
  ASSERT_TRUE(env.Step(core::Vector<float>::Constant(1, 1.0f), out).ok());
  EXPECT_EQ(out.obs(1), 0.0f);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_EQ(out.obs(1), 0.0f);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_GT(out.obs(1), 0.1f);
}

TEST(Randomization, ObservationNoiseHasTheConfiguredStd) {
  PendulumOptions o;
  o.randomize.obs_noise_std = 0.1;
  Pendulum env(o);
  core::Vector<float> obs(3);
  StepOutput out;
  out.Resize(env.spec());
  double sum = 0, sum2 = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    env.Reset(obs);
    env.SetState(0.0, 0.0);
    ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
    const double noise = out.obs(2);  // theta_dot stays 0 at the top with zero torque
    sum += noise, sum2 += noise * noise;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.1, 0.005);
}

}  // namespace
}  // namespace tailsafe::envs
