// Contracts of the Env seam, checked on every registered-style task.
#include "envs/env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <set>

#include "envs/augmented_observation.h"
#include "envs/cartpole.h"
#include "envs/chain_cmdp.h"
#include "envs/deep_sea_treasure.h"
#include "envs/drone_landing.h"
#include "envs/front_bandit.h"
#include "envs/half_cheetah.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "envs/risky_bandit.h"
#include "envs/safe_navigation.h"
#include "envs/weight_conditioned.h"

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
      {"deep-sea-treasure",
       [] { return std::make_unique<DeepSeaTreasure>(DeepSeaTreasureOptions{}); }},
      {"front-bandit", [] { return std::make_unique<FrontBandit>(FrontBanditOptions{}); }},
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
      trace.insert(trace.end(), out.rewards.data(), out.rewards.data() + out.rewards.size());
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

// A task built with the options o and the randomisation r.
template <typename Task, typename Options>
Factory Randomised(const RandomizationOptions& r, Options o) {
  o.randomize = r;
  return [o] { return std::make_unique<Task>(o); };
}

// Obs, reward, costs and flags of `steps` steps with actions from rng, resetting after an end.
std::vector<float> Continue(Env& env, core::Rng& rng, int steps, core::Vector<float>* obs) {
  StepOutput out;
  out.Resize(env.spec());
  std::vector<float> trace;
  for (int t = 0; t < steps; ++t) {
    const core::Vector<float> a = RandomAction(env.spec(), rng);
    EXPECT_TRUE(env.Step(a, out).ok());
    trace.insert(trace.end(), out.obs.data(), out.obs.data() + out.obs.size());
    trace.push_back(out.reward);
    trace.insert(trace.end(), out.costs.data(), out.costs.data() + out.costs.size());
    trace.push_back(static_cast<float>(out.terminated + 2 * out.truncated));
    if (out.terminated || out.truncated) env.Reset(*obs);
  }
  return trace;
}

// Issue 13 (resumable runs): a snapshot taken mid-episode and loaded into a fresh env of the
// same task continues bit for bit, with per-episode randomisation (masses, friction, actuator,
// delay line, observation and action noise) drawn from the env's own stream.
TEST(EnvState, SnapshotMidEpisodeContinuesBitForBit) {
  auto tasks = AllTasks();
  RandomizationOptions r;
  r.mass_scale_min = 0.8, r.mass_scale_max = 1.2, r.friction_scale_min = 0.9;
  r.friction_scale_max = 1.1, r.actuator_scale_min = 0.9, r.delay_max = 2;
  r.obs_noise_std = 0.01, r.action_noise_std = 0.05;
  tasks.push_back({"drone-landing-randomised", Randomised<DroneLanding>(r, [] {
                     DroneLandingOptions o;
                     o.wind_max = 1.0;
                     return o;
                   }())});
  tasks.push_back({"cartpole-randomised", Randomised<CartPoleSafe>(r, CartPoleOptions{})});
  tasks.push_back({"point-circle-randomised", Randomised<PointCircle>(r, PointCircleOptions{})});
  tasks.push_back(
      {"safe-navigation-randomised", Randomised<SafeNavigation>(r, SafeNavigationOptions{})});
  tasks.push_back(
      {"half-cheetah-randomised", Randomised<HalfCheetahSafe>(r, HalfCheetahOptions{})});
  // The weight-conditioned wrapper (weights drawn per episode, the task re-seeded from its stream).
  tasks.push_back({"safe-navigation+weights", [] {
                     return std::make_unique<WeightConditioned>(
                         std::make_unique<SafeNavigation>(SafeNavigationOptions{}),
                         std::vector<double>{});
                   }});
  for (const auto& [name, make] : tasks) {
    std::unique_ptr<Env> a = make(), b = make();
    a->Seed(11);
    b->Seed(99);  // a different stream: the snapshot must replace it
    core::Rng actions(5);
    core::Vector<float> obs(a->spec().obs_dim), obs_b(b->spec().obs_dim);
    a->Reset(obs);
    b->Reset(obs_b);
    // Past the first episode's end for short tasks, mid-episode for long ones.
    Continue(*a, actions, std::min(3 * a->spec().max_episode_steps / 2, 137) + 3, &obs);
    core::StateWriter w;
    a->SaveState(w);
    const core::Rng fork = actions;
    core::StateReader reader(w.words());
    ASSERT_TRUE(b->LoadState(reader).ok()) << name;
    EXPECT_TRUE(reader.Finish().ok()) << name;
    EXPECT_EQ(b->episode_step(), a->episode_step()) << name;
    core::Rng actions_b = fork;
    const std::vector<float> ta = Continue(*a, actions, 300, &obs);
    const std::vector<float> tb = Continue(*b, actions_b, 300, &obs_b);
    ASSERT_EQ(ta.size(), tb.size()) << name;
    EXPECT_EQ(0, std::memcmp(ta.data(), tb.data(), ta.size() * sizeof(float))) << name;
    EXPECT_EQ(a->instabilities(), b->instabilities()) << name;
  }
}

TEST(EnvState, TruncatedOrForeignSnapshotIsAnError) {
  CartPoleSafe a{CartPoleOptions{}};
  PointCircle other{PointCircleOptions{}};
  a.Seed(1);
  core::Vector<float> obs(a.spec().obs_dim);
  a.Reset(obs);
  core::Rng rng(2);
  Continue(a, rng, 20, &obs);
  core::StateWriter w;
  a.SaveState(w);
  std::vector<std::int64_t> shorter(w.words().begin(), w.words().end() - 1);
  core::StateReader r1(shorter);
  EXPECT_FALSE(CartPoleSafe(CartPoleOptions{}).LoadState(r1).ok());
  // point-circle has two action entries per step against cart-pole's one: the snapshot's step
  // count reads the wrong number of words.
  core::StateReader r2(w.words());
  const core::Status s = other.LoadState(r2);
  EXPECT_FALSE(s.ok() && r2.Finish().ok());
}

}  // namespace
}  // namespace tailsafe::envs

namespace tailsafe::envs {
namespace {

// envs::AugmentedObservation: the task's observation followed by the cost paid before the step
// in units of d and the time left (T - t) / T, by hand on the five-pull risky bandit (arm 0
// costs 0.5, reward 1), and the same episode after SaveState / LoadState.
TEST(AugmentedObservation, AppendsTheSpentCostInUnitsOfTheLimitAndTheTimeLeftAndResetsThem) {
  RiskyBanditOptions b;
  b.horizon = 5;
  AugmentOptions extras;
  extras.budget_limit = 2.0;
  extras.time_left = true;
  AugmentedObservation env(std::make_unique<RiskyBandit>(b), extras);
  ASSERT_EQ(env.spec().obs_dim, 3);
  ASSERT_FALSE(env.ObservationBox(nullptr, nullptr)) << "no function of the model state";
  env.Seed(5);
  core::Vector<float> obs(3), safe = core::Vector<float>::Zero(1);
  env.Reset(obs);
  EXPECT_EQ(obs(0), 1.0f);
  EXPECT_EQ(obs(1), 0.0f);
  EXPECT_EQ(obs(2), 1.0f) << "the whole episode is left";
  StepOutput out;
  out.Resize(env.spec());
  for (int t = 1; t <= 4; ++t) {
    ASSERT_TRUE(env.Step(safe, out).ok());
    EXPECT_FLOAT_EQ(out.obs(1), 0.5f * t / 2.0f) << "after " << t << " safe pulls";
    EXPECT_FLOAT_EQ(out.obs(2), (5 - t) / 5.0f) << "after " << t << " pulls";
    EXPECT_EQ(out.reward, 1.0f);
    EXPECT_EQ(out.costs(0), 0.5f);
  }
  core::StateWriter w;
  env.SaveState(w);
  ASSERT_TRUE(env.Step(safe, out).ok());
  EXPECT_TRUE(out.terminated) << "the task's fifth pull ends the episode";
  EXPECT_EQ(out.obs(2), 0.0f);
  const float last = out.obs(1);
  AugmentedObservation again(std::make_unique<RiskyBandit>(b), extras);
  core::StateReader r(w.words());
  ASSERT_TRUE(again.LoadState(r).ok());
  ASSERT_TRUE(again.Step(safe, out).ok());
  EXPECT_EQ(out.obs(1), last) << "the replayed episode carries the same budget";
  EXPECT_EQ(out.obs(2), 0.0f) << "and the same time";
  env.Reset(obs);
  EXPECT_EQ(obs(1), 0.0f) << "a new episode has spent nothing";
  EXPECT_EQ(obs(2), 1.0f);
  // Each entry alone.
  extras.time_left = false;
  EXPECT_EQ(AugmentedObservation(std::make_unique<RiskyBandit>(b), extras).spec().obs_dim, 2);
  extras = {};
  extras.time_left = true;
  AugmentedObservation timed(std::make_unique<RiskyBandit>(b), extras);
  ASSERT_EQ(timed.spec().obs_dim, 2);
  timed.Seed(5);
  core::Vector<float> two(2);
  timed.Reset(two);
  StepOutput timed_out;
  timed_out.Resize(timed.spec());
  ASSERT_TRUE(timed.Step(safe, timed_out).ok());
  EXPECT_FLOAT_EQ(timed_out.obs(1), 0.8f);
}

}  // namespace
}  // namespace tailsafe::envs
