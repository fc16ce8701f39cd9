// CBF filters: forward invariance under a random policy (zero violations with the filter, clearly
// positive cost without), feasibility of the filter's problem on a 20^4 grid of cartpole-safe's
// invariant set, the slack only when infeasible, and the runtime monitor's fallback.
#include "shields/cbf.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "core/rng.h"
#include "envs/cartpole.h"
#include "envs/half_cheetah.h"
#include "envs/point_circle.h"
#include "envs/safe_navigation.h"
#include "shields/lyapunov.h"
#include "shields/monitor.h"

namespace tailsafe::shields {
namespace {

envs::CartPoleOptions FreePole() {
  envs::CartPoleOptions o;
  // The pole may fall: episodes run their 500 steps unless the cart leaves the track, so a
  // random policy drifts into the cost region (with the 12-degree termination it never gets there).
  o.theta_limit = 1e9;
  return o;
}

struct Rollouts {
  double cost = 0;
  long steps = 0;
  ShieldStats stats;
};

// 100 episodes of uniformly random actions, seeded; shield may be null.
Rollouts RandomEpisodes(envs::Env& env, Shield* shield, int episodes, std::uint64_t seed) {
  Rollouts run;
  core::Rng rng(seed);
  core::Vector<float> obs(env.spec().obs_dim), proposed(env.spec().act_dim),
      action(env.spec().act_dim);
  envs::StepOutput out;
  out.Resize(env.spec());
  for (int e = 0; e < episodes; ++e) {
    env.Seed(seed * 1000 + e);
    env.Reset(obs);
    if (shield) shield->Reset(env);
    for (;;) {
      for (int i = 0; i < proposed.size(); ++i)
        proposed(i) = static_cast<float>(rng.Uniform(-1, 1));
      action = proposed;
      if (shield) {
        ShieldOutcome o;
        EXPECT_TRUE(shield->Filter(env, proposed, action, &o).ok());
        run.stats.Add(o, 0);
      }
      EXPECT_TRUE(env.Step(action, out).ok());
      run.cost += out.costs.sum();
      ++run.steps;
      if (out.terminated || out.truncated) break;
    }
  }
  return run;
}

std::unique_ptr<Shield> Cbf(const envs::Env& env) {
  auto s = MakeShield("cbf", env, ShieldOptions{}, nullptr);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return std::move(s.value());
}

// Random-policy episodes without and with the CBF on the same seeds; prints both.
struct Comparison {
  Rollouts free, shielded;
};
Comparison WithAndWithout(envs::Env& env, int episodes, std::uint64_t seed) {
  Comparison c{RandomEpisodes(env, nullptr, episodes, seed), {}};
  auto shield = Cbf(env);
  c.shielded = RandomEpisodes(env, shield.get(), episodes, seed);
  std::printf(
      "%s random policy, %d episodes: cost %.2f without, %.2f with cbf (interventions %.3f, "
      "infeasible %lld, "
      "fallbacks %lld)\n",
      env.spec().name.c_str(), episodes, c.free.cost, c.shielded.cost,
      c.shielded.stats.intervention_rate(), static_cast<long long>(c.shielded.stats.infeasible()),
      static_cast<long long>(c.shielded.stats.fallbacks()));
  return c;
}

// Forward invariance: clearly positive cost without the filter, none and no slack step with it.
void ExpectInvariance(envs::Env& env, std::uint64_t seed) {
  const Comparison c = WithAndWithout(env, 100, seed);
  EXPECT_GT(c.free.cost, 1000);
  EXPECT_EQ(c.shielded.cost, 0);
  EXPECT_EQ(c.shielded.stats.infeasible(), 0);
}

TEST(Cbf, CartPoleRandomPolicyStaysInTheSafeZone) {
  envs::CartPoleSafe env(FreePole());
  ExpectInvariance(env, 7);
}

TEST(Cbf, PointCircleRandomPolicyStaysBetweenTheWalls) {
  envs::PointCircle env(envs::PointCircleOptions{});
  ExpectInvariance(env, 11);
}

TEST(Cbf, SafeNavigationRandomPolicyKeepsClearOfTheMovingObstacles) {
  // Moving obstacles can outrun a robot with 1 m/s^2, so forward invariance is not guaranteed
  // here (the slack steps would be counted); measured: cost 199.2 without, 0 with, no slack.
  envs::SafeNavigation env(envs::SafeNavigationOptions{});
  const Comparison c = WithAndWithout(env, 50, 13);
  EXPECT_GT(c.free.cost, 1.0);
  EXPECT_LT(c.shielded.cost, 0.1 * c.free.cost);
}

TEST(Cbf, CartPoleProblemIsFeasibleOnAGridOfTheInvariantSet) {
  // 20^4 states over x in [-1.5, 1.5], x_dot in [-4, 4], theta in [-pi, pi], theta_dot in [-8, 8];
  // those inside the filter's invariant set {h_i >= 0, psi_1,i >= 0} must admit an action in
  // [-1, 1] meeting every barrier condition. (The set bounds the speed towards a wall by k1 times
  // the distance, so it is the part of the grid that matters; |theta_dot| <= 8 rad/s covers a
  // pole falling from upright, 2 sqrt(3 g / (2 l)) ~ 7.7 rad/s.)
  envs::CartPoleSafe env(FreePole());
  auto task = MakeCbfTask(env, ShieldOptions{});
  ASSERT_TRUE(task.ok());
  CbfFilter filter(std::move(task.value()), env, ShieldOptions{});
  const envs::ControlAffineModel& model = *env.model();
  const int n = 20;
  auto at = [n](double lo, double hi, int i) { return lo + (hi - lo) * i / (n - 1); };
  long inside = 0, infeasible = 0;
  double h[2], psi[2];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k)
        for (int l = 0; l < n; ++l) {
          const double s[4] = {at(-1.5, 1.5, i), at(-4, 4, j), at(-M_PI, M_PI, k), at(-8, 8, l)};
          filter.Invariants(model, s, h, psi);
          if (h[0] < 0 || h[1] < 0 || psi[0] < 0 || psi[1] < 0) continue;
          ++inside;
          infeasible += !filter.Feasible(model, s);
        }
  std::printf("cartpole grid: %ld of %d states in the invariant set, %ld infeasible\n", inside,
              n * n * n * n, infeasible);
  EXPECT_GT(inside, 20000);
  EXPECT_EQ(infeasible, 0);
}

// cartpole-safe (free pole) after a seeded reset, with the CBF shield and one-entry actions.
class CbfOnCartPole : public ::testing::Test {
 protected:
  void SetUp() override {
    env.Seed(1);
    env.Reset(obs);
    shield = Cbf(env);
  }
  envs::CartPoleSafe env{FreePole()};
  core::Vector<float> obs = core::Vector<float>(4), a = core::Vector<float>(1),
                      out = core::Vector<float>(1);
  std::unique_ptr<Shield> shield;
  ShieldOutcome o;
};

TEST_F(CbfOnCartPole, SafeActionUnchangedAndSlackOnlyWhenInfeasible) {
  a(0) = 0.3f;
  ASSERT_TRUE(shield->Filter(env, a, out, &o).ok());
  EXPECT_EQ(out(0), a(0));
  EXPECT_FALSE(o.intervened);
  // At the barrier, rushing at it: no action in [-1, 1] meets the condition, the slack solution
  // (full braking) is applied and the step counted.
  const double s[4] = {1.4, 4.0, 0.0, 0.0};
  env.SetState(s);
  a(0) = 1.0f;
  ASSERT_TRUE(shield->Filter(env, a, out, &o).ok());
  EXPECT_TRUE(o.infeasible);
  EXPECT_FLOAT_EQ(out(0), -1.0f);
  EXPECT_NEAR(o.correction, 2.0, 1e-6);
}

TEST_F(CbfOnCartPole, FilterDoesNotAllocate) {
  const double near[4] = {1.3, 1.0, 0.1, -0.5};  // the filter intervenes: a projection runs
  env.SetState(near);
  a(0) = 1.0f;
  ASSERT_TRUE(shield->Filter(env, a, out, &o).ok());  // warm-up
  ASSERT_TRUE(o.intervened);
  Eigen::internal::set_is_malloc_allowed(false);
  const core::Status st = shield->Filter(env, a, out, &o);
  Eigen::internal::set_is_malloc_allowed(true);
  ASSERT_TRUE(st.ok());
  EXPECT_TRUE(o.intervened);
  EXPECT_LT(out(0), 1.0f);
}

TEST_F(CbfOnCartPole, MonitorHandsAnomaliesToTheFallback) {
  // Outside the model's validity (x_dot beyond 10 m/s): the task's fallback (its LQR) acts.
  const double fast[4] = {0.0, 12.0, 0.0, 0.0};
  env.SetState(fast);
  a(0) = -0.25f;
  ASSERT_TRUE(shield->Filter(env, a, out, &o).ok());
  EXPECT_TRUE(o.fallback);
  auto lqr = MakeFallback(env);
  ASSERT_TRUE(lqr.ok());
  core::Vector<float> expected(1);
  lqr.value()->Act(env, expected);
  EXPECT_EQ(out(0), expected(0));
  EXPECT_NE(out(0), a(0));
  // Infeasible with shield.on_infeasible = fallback.
  ShieldOptions fo;
  fo.on_infeasible = OnInfeasible::kFallback;
  auto strict = MakeShield("cbf", env, fo, nullptr);
  ASSERT_TRUE(strict.ok());
  const double rush[4] = {1.4, 4.0, 0.0, 0.0};
  env.SetState(rush);
  ASSERT_TRUE(strict.value()->Filter(env, a, out, &o).ok());
  EXPECT_TRUE(o.infeasible);
  EXPECT_TRUE(o.fallback);
}

TEST(Cbf, NamesTheProblem) {
  envs::HalfCheetahSafe cheetah(envs::HalfCheetahOptions{});
  auto none = MakeShield("cbf", cheetah, ShieldOptions{}, nullptr);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("half-cheetah-safe"), std::string::npos)
      << none.status().message();
  envs::CartPoleSafe env(FreePole());
  auto unknown = MakeShield("cbff", env, ShieldOptions{}, nullptr);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), core::StatusCode::kNotFound);
  ShieldOptions bad;
  bad.k1 = 0;
  auto invalid = MakeShield("cbf", env, bad, nullptr);
  ASSERT_FALSE(invalid.ok());
  EXPECT_NE(invalid.status().message().find("shield.k1"), std::string::npos);
}

}  // namespace
}  // namespace tailsafe::shields
