#include "shields/lyapunov.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "core/rng.h"
#include "envs/cartpole.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "tests/testing/sanitizer.h"

// Counts calls of the global operator new, so that the no-allocation test also sees std
// containers and strings (Eigen's own allocations are caught by EIGEN_RUNTIME_NO_MALLOC). The
// replacement only counts and forwards to malloc; it is the only one in shields_unit_tests.
namespace {
std::atomic<long> g_news{0};
}  // namespace
// GCC 12 flags free() of operator new's memory (-Wmismatched-new-delete) although both are
// replaced here as a pair.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  g_news.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace tailsafe::shields {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

envs::CartPoleOptions CartPoleContinuous() { return {}; }

double SpectralRadius(const MatrixXd& m) {
  return Eigen::EigenSolver<MatrixXd>(m).eigenvalues().cwiseAbs().maxCoeff();
}

// ---------------------------------------------------------------------------------------------
// The math.

TEST(Dare, ScalarMatchesTheClosedForm) {
  // a = 2, b = q = r = 1: p = 1 + 4p - 4p^2 / (1 + p)  <=>  p^2 - 4p - 1 = 0, p = 2 + sqrt(5).
  const MatrixXd a = MatrixXd::Constant(1, 1, 2.0), one = MatrixXd::Constant(1, 1, 1.0);
  DareSummary summary;
  const auto p = SolveDare(a, one, one, one, &summary);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_NEAR(p.value()(0, 0), 2 + std::sqrt(5.0), 1e-12);
  EXPECT_LT(summary.residual, 1e-14);
}

TEST(Dare, AgreesWithTheRiccatiRecursionRunToConvergence) {
  // A random unstable 3 x 3 system with two inputs: the doubling answer is the fixed point of
  // P <- Q + A'PA - A'PB (R + B'PB)^-1 B'PA iterated from P = Q (symmetrised each step: the
  // antisymmetric part of the rounding errors grows like A' X A, here by ~3 per step).
  core::Rng rng(7);
  MatrixXd a(3, 3), b(3, 2);
  for (int i = 0; i < 9; ++i) a.data()[i] = rng.Uniform(-1, 1);
  for (int i = 0; i < 6; ++i) b.data()[i] = rng.Uniform(-1, 1);
  a += 0.5 * MatrixXd::Identity(3, 3);
  const MatrixXd q = MatrixXd::Identity(3, 3), r = 0.3 * MatrixXd::Identity(2, 2);
  const auto p = SolveDare(a, b, q, r);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  MatrixXd rec = q;
  for (int k = 0; k < 2000; ++k) {
    const MatrixXd bpa = b.transpose() * rec * a;
    const MatrixXd next = q + a.transpose() * rec * a -
                          bpa.transpose() * (r + b.transpose() * rec * b).ldlt().solve(bpa);
    rec = 0.5 * (next + next.transpose());
  }
  EXPECT_LT((p.value() - rec).norm() / rec.norm(), 1e-10);
  EXPECT_LT(DareResidual(a, b, q, r, p.value()), 1e-12);
}

TEST(Dare, RejectsAnUnstabilisablePair) {
  // An unstable mode the input does not reach: the iteration cannot converge.
  const MatrixXd a = (MatrixXd(2, 2) << 1.5, 0, 0, 0.5).finished();
  const MatrixXd b = (MatrixXd(2, 1) << 0, 1).finished();
  const auto p = SolveDare(a, b, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1));
  EXPECT_FALSE(p.ok());
}

TEST(Zoh, DoubleIntegratorMatchesTheClosedForm) {
  // s = (x, v), x_dot = v, v_dot = u: A = [1 dt; 0 1], B = (dt^2 / 2, dt).
  const MatrixXd a_c = (MatrixXd(2, 2) << 0, 1, 0, 0).finished();
  const MatrixXd b_c = (MatrixXd(2, 1) << 0, 1).finished();
  MatrixXd a, b;
  DiscretizeZoh(a_c, b_c, 0.3, &a, &b);
  EXPECT_NEAR(a(0, 0), 1, 1e-15);
  EXPECT_NEAR(a(0, 1), 0.3, 1e-15);
  EXPECT_NEAR(a(1, 0), 0, 1e-15);
  EXPECT_NEAR(a(1, 1), 1, 1e-15);
  EXPECT_NEAR(b(0), 0.045, 1e-15);
  EXPECT_NEAR(b(1), 0.3, 1e-15);
}

TEST(Zoh, MatrixExponentialOfALargeRotationIsExact) {
  // exp([0 w; -w 0]) = [cos w, sin w; -sin w, cos w], with w large enough to need squarings.
  const double w = 7.3;
  const MatrixXd e = MatrixExponential((MatrixXd(2, 2) << 0, w, -w, 0).finished());
  EXPECT_NEAR(e(0, 0), std::cos(w), 1e-13);
  EXPECT_NEAR(e(0, 1), std::sin(w), 1e-13);
  EXPECT_NEAR(e(1, 0), -std::sin(w), 1e-13);
  EXPECT_NEAR(e(1, 1), std::cos(w), 1e-13);
}

TEST(Lqr, NumericJacobianOfTheLinearPointMassIsExact) {
  const envs::PointMassModel model(1.0, 1.0, 2.0, 1.125);
  const VectorXd s = (VectorXd(4) << 0.3, -0.2, 0.5, 0.1).finished();
  const MatrixXd jac = NumericJacobian(model, s);
  MatrixXd expected = MatrixXd::Zero(4, 4);
  expected(0, 2) = expected(1, 3) = 1;
  expected(2, 2) = expected(3, 3) = -1;
  EXPECT_LT((jac - expected).cwiseAbs().maxCoeff(), 1e-9);
}

// ---------------------------------------------------------------------------------------------
// The LQR controller.

TEST(Lqr, CartPoleDareConvergesAndTheClosedLoopIsStable) {
  envs::CartPoleSafe env(CartPoleContinuous());
  const auto lqr = MakeLqr(env);
  ASSERT_TRUE(lqr.ok()) << lqr.status().ToString();
  const LqrController& c = lqr.value();
  EXPECT_LT(c.dare.residual, 1e-9);
  EXPECT_LT(DareResidual(c.a, c.b, c.q, c.r, c.p), 1e-9);
  std::printf("cartpole DARE: residual %.3g after %d doubling steps\n", c.dare.residual,
              c.dare.iterations);
  // The open loop is unstable (the pole falls), the closed loop A - B K is not.
  EXPECT_GT(SpectralRadius(c.a), 1.0);
  const double rho = SpectralRadius(c.a - c.b * c.k);
  EXPECT_LT(rho, 1.0);
  std::printf("cartpole closed-loop spectral radius %.6f\n", rho);
  // P is symmetric positive definite (V is a Lyapunov candidate).
  EXPECT_LT((c.p - c.p.transpose()).norm(), 1e-12 * c.p.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(c.p).eigenvalues().minCoeff(), 0);
}

TEST(Lqr, LinearisedClosedLoopDecreasesVFasterThanTheDefaultRate) {
  // Near s* the LQR action itself is admissible for the filter: on the continuous linearisation
  // A_c - B_c K, dV/dt = e' (P A_cl + A_cl' P) e <= -r* V with r* the smallest generalised
  // eigenvalue of (-(P A_cl + A_cl' P), P); the default shield.lyapunov_rate must stay below r*.
  for (int task = 0; task < 2; ++task) {
    envs::CartPoleSafe cartpole(CartPoleContinuous());
    envs::PointCircle point({});
    const envs::Env& env = task == 0 ? static_cast<const envs::Env&>(cartpole) : point;
    const auto lqr = MakeLqr(env);
    ASSERT_TRUE(lqr.ok());
    const LqrController& c = lqr.value();
    const int n = static_cast<int>(c.p.rows()), m = static_cast<int>(c.k.rows());
    MatrixXd g(n, m);
    env.model()->InputMatrix(c.equilibrium.data(), g.data());
    const MatrixXd a_cl = NumericJacobian(*env.model(), c.equilibrium) - c.action_scale * g * c.k;
    const MatrixXd lyap = -(c.p * a_cl + a_cl.transpose() * c.p);
    const double rate =
        Eigen::GeneralizedSelfAdjointEigenSolver<MatrixXd>(lyap, c.p).eigenvalues().minCoeff();
    std::printf("%s: LQR decay rate of V on the linearisation %.3f 1/s\n", env.spec().name.c_str(),
                rate);
    EXPECT_GT(rate, ShieldOptions{}.lyapunov_rate);
  }
}

TEST(Lqr, BalancesThePoleInTheOdeCartPoleFromSmallRandomStates) {
  envs::CartPoleSafe env(CartPoleContinuous());
  const auto lqr = MakeLqr(env);
  ASSERT_TRUE(lqr.ok());
  envs::StepOutput out;
  out.Resize(env.spec());
  Eigen::VectorXf obs(4), action(1);
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    env.Seed(seed);
    env.Reset(obs);  // uniform in [-0.05, 0.05]^4
    int steps = 0;
    double s[4];
    for (; steps < 500; ++steps) {
      env.GetState(s);
      lqr.value().Act(s, action.data());
      ASSERT_TRUE(env.Step(action, out).ok());
      if (out.terminated || out.truncated) break;
    }
    env.GetState(s);
    EXPECT_FALSE(out.terminated) << "seed " << seed << ": the pole fell after " << steps;
    EXPECT_EQ(env.episode_step(), 500) << "seed " << seed;
    EXPECT_LT(std::abs(s[0]), 0.02) << "seed " << seed << ": x does not return to 0";
    EXPECT_LT(std::abs(s[2]), 0.005) << "seed " << seed;
  }
}

TEST(Lqr, PointCircleBrakesToTheOrigin) {
  envs::PointCircle env({});
  const auto fallback = MakeFallback(env);
  ASSERT_TRUE(fallback.ok()) << fallback.status().ToString();
  envs::StepOutput out;
  out.Resize(env.spec());
  Eigen::VectorXf obs(4), action(2);
  core::Rng rng(3);
  for (int episode = 0; episode < 3; ++episode) {
    env.Seed(10 + episode);
    env.Reset(obs);
    const double start[4] = {rng.Uniform(-0.8, 0.8), rng.Uniform(-0.8, 0.8), rng.Uniform(-1.5, 1.5),
                             rng.Uniform(-1.5, 1.5)};
    env.SetState(start);
    for (int k = 0; k < 200; ++k) {
      fallback.value()->Act(env, action);
      ASSERT_TRUE(env.Step(action, out).ok());
    }
    double s[4];
    env.GetState(s);
    EXPECT_LT(Eigen::Map<const Eigen::Vector4d>(s).norm(), 1e-2) << "episode " << episode;
  }
}

TEST(Lqr, FallbackActsAsTheLqr) {
  envs::CartPoleSafe env(CartPoleContinuous());
  const auto lqr = MakeLqr(env);
  const auto fallback = MakeFallback(env);
  ASSERT_TRUE(lqr.ok() && fallback.ok());
  Eigen::VectorXf obs(4), a(1);
  env.Seed(4);
  env.Reset(obs);
  const double s[4] = {0.3, -0.1, 0.05, 0.2};
  env.SetState(s);
  double read[4];
  env.GetState(read);
  float expected;
  lqr.value().Act(read, &expected);
  fallback.value()->Act(env, a);
  EXPECT_EQ(a(0), expected);
  // A large error saturates at the box.
  const double far[4] = {-2, 0, 0.5, 0};
  lqr.value().Act(far, &expected);
  EXPECT_EQ(std::abs(expected), 1.0f);
}

TEST(Lqr, TasksWithoutAnEquilibriumAreInvalidArguments) {
  envs::Pendulum pendulum({});
  envs::CartPoleOptions discrete;
  discrete.discrete = true;
  envs::CartPoleSafe discrete_cartpole(discrete);
  for (const envs::Env* env : {static_cast<const envs::Env*>(&pendulum),
                               static_cast<const envs::Env*>(&discrete_cartpole)}) {
    EXPECT_EQ(MakeLqr(*env).status().code(), core::StatusCode::kInvalidArgument);
    EXPECT_EQ(MakeFallback(*env).status().code(), core::StatusCode::kInvalidArgument);
    EXPECT_EQ(MakeLyapunovFilter(*env, {}).status().code(), core::StatusCode::kInvalidArgument);
  }
  envs::CartPoleSafe env(CartPoleContinuous());
  LqrWeights bad;
  bad.r = VectorXd::Constant(1, 0.0);
  EXPECT_EQ(MakeLqr(env, bad).status().code(), core::StatusCode::kInvalidArgument);
  ShieldOptions negative;
  negative.lyapunov_rate = -1;
  EXPECT_EQ(MakeLyapunovFilter(env, negative).status().code(), core::StatusCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// The Lyapunov filter.

// dV/dt + rate V at env's state for action a, and the size of its terms (for a relative bound).
struct Decrease {
  double value, scale;
};
Decrease DecreaseAt(const LyapunovFilter& filter, const envs::Env& env, const float* a,
                    double rate) {
  double s[4];
  env.GetState(s);
  const float zero[2] = {0, 0};
  const double v = filter.Value(s);
  const double drift = filter.Derivative(*env.model(), s, zero);
  const double total = filter.Derivative(*env.model(), s, a);
  return {total + rate * v, std::abs(drift) + std::abs(total - drift) + rate * v};
}

template <typename EnvT>
void ExpectDecreaseWheneverFeasible(EnvT* env, double spread, double velocity_spread) {
  const ShieldOptions options;
  auto made = MakeLyapunovFilter(*env, options);
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  auto* filter = static_cast<LyapunovFilter*>(made.value().get());
  const int m = env->spec().act_dim;
  Eigen::VectorXf obs(4), proposed(m), out(m);
  env->Seed(1);
  env->Reset(obs);
  core::Rng rng(11);
  int feasible = 0, intervened = 0;
  const int trials = testing::Trials(400);
  for (int t = 0; t < trials; ++t) {
    const double s[4] = {rng.Uniform(-spread, spread), rng.Uniform(-spread, spread),
                         rng.Uniform(-velocity_spread, velocity_spread),
                         rng.Uniform(-velocity_spread, velocity_spread)};
    env->SetState(s);
    for (int j = 0; j < m; ++j) proposed(j) = static_cast<float>(rng.Uniform(-1, 1));
    ShieldOutcome outcome;
    ASSERT_TRUE(filter->Filter(*env, proposed, out, &outcome).ok());
    EXPECT_TRUE((out.array() >= -1).all() && (out.array() <= 1).all());
    if (outcome.infeasible) continue;
    ++feasible;
    intervened += outcome.intervened;
    const Decrease d = DecreaseAt(*filter, *env, out.data(), options.lyapunov_rate);
    EXPECT_LE(d.value, 1e-9 * d.scale) << "trial " << t;
    EXPECT_NEAR(outcome.correction, (out.cast<double>() - proposed.cast<double>()).norm(), 1e-12);
  }
  // Near the equilibrium the LQR's own action is admissible, so the set is rarely empty.
  EXPECT_GT(feasible, trials * 9 / 10);
  EXPECT_GT(intervened, 0);
}

TEST(LyapunovFilter, OutputDecreasesVNearTheCartPoleEquilibrium) {
  envs::CartPoleSafe env(CartPoleContinuous());
  // (x, x_dot) and (theta, theta_dot) in the ranges of SetState's argument order.
  ExpectDecreaseWheneverFeasible(&env, 0.05, 0.05);
}

TEST(LyapunovFilter, OutputDecreasesVNearThePointCircleOrigin) {
  envs::PointCircle env({});
  ExpectDecreaseWheneverFeasible(&env, 0.3, 0.3);
}

TEST(LyapunovFilter, LeavesAnAdmissibleActionBitForBitUnchanged) {
  envs::CartPoleSafe env(CartPoleContinuous());
  const ShieldOptions options;
  auto made = MakeLyapunovFilter(env, options);
  ASSERT_TRUE(made.ok());
  auto* filter = static_cast<LyapunovFilter*>(made.value().get());
  Eigen::VectorXf obs(4), proposed(1), out(1);
  env.Seed(2);
  env.Reset(obs);
  core::Rng rng(5);
  int checked = 0;
  for (int t = 0; t < 200 && checked < 50; ++t) {
    const double s[4] = {rng.Uniform(-0.05, 0.05), rng.Uniform(-0.05, 0.05),
                         rng.Uniform(-0.05, 0.05), rng.Uniform(-0.05, 0.05)};
    env.SetState(s);
    proposed(0) = static_cast<float>(rng.Uniform(-1, 1)) + 1e-9f;  // not a round number
    // Only actions that meet the condition with a clear margin.
    const Decrease d = DecreaseAt(*filter, env, proposed.data(), options.lyapunov_rate);
    if (d.value > -1e-3 * d.scale) continue;
    ++checked;
    ShieldOutcome outcome;
    ASSERT_TRUE(filter->Filter(env, proposed, out, &outcome).ok());
    EXPECT_EQ(std::memcmp(out.data(), proposed.data(), sizeof(float)), 0);
    EXPECT_FALSE(outcome.intervened);
    EXPECT_FALSE(outcome.infeasible);
    EXPECT_EQ(outcome.correction, 0.0);
  }
  EXPECT_GE(checked, 20);
}

TEST(LyapunovFilter, RelaxedStepMinimisesTheSlackPenalisedDistance) {
  // Far from the equilibrium the decrease condition can fail for every action in the box; the
  // filter then minimises 1/2 (a - a0)^2 + rho/2 max(0, (c a - b) / |c|)^2 over the box (header),
  // checked here against a fine grid.
  envs::CartPoleSafe env(CartPoleContinuous());
  ShieldOptions options;
  options.slack_penalty = 10.0;  // small, so that the optimum is interior and not bang-bang
  auto made = MakeLyapunovFilter(env, options);
  ASSERT_TRUE(made.ok());
  auto* filter = static_cast<LyapunovFilter*>(made.value().get());
  Eigen::VectorXf obs(4), proposed(1), out(1);
  env.Seed(3);
  env.Reset(obs);
  core::Rng rng(9);
  int infeasible = 0;
  for (int t = 0; t < 100; ++t) {
    const double s[4] = {rng.Uniform(-1, 1), rng.Uniform(-2, 2), rng.Uniform(-0.2, 0.2),
                         rng.Uniform(-2, 2)};
    env.SetState(s);
    proposed(0) = static_cast<float>(rng.Uniform(-1, 1));
    ShieldOutcome outcome;
    ASSERT_TRUE(filter->Filter(env, proposed, out, &outcome).ok());
    if (!outcome.infeasible) continue;
    ++infeasible;
    EXPECT_GT(filter->last_slack(), 0);
    // dV/dt + rate V = c a - b0 is affine in a: read c and b0 from two actions.
    const float zero = 0, one = 1;
    const double at0 = DecreaseAt(*filter, env, &zero, options.lyapunov_rate).value;
    const double c = DecreaseAt(*filter, env, &one, options.lyapunov_rate).value - at0;
    auto objective = [&](double a) {
      const double excess = std::max(0.0, c * a + at0) / std::abs(c);  // in action units
      return 0.5 * (a - proposed(0)) * (a - proposed(0)) +
             0.5 * options.slack_penalty * excess * excess;
    };
    double best = objective(-1.0);
    for (int i = 0; i <= 200000; ++i) best = std::min(best, objective(-1.0 + i * 1e-5));
    EXPECT_LE(objective(out(0)), best + 1e-6 * (1 + std::abs(best))) << "trial " << t;
  }
  EXPECT_GT(infeasible, 5);
}

// Mean episode length of a uniformly random policy on cartpole-safe, with or without the filter.
double RandomPolicyEpisodeLength(bool shielded, int episodes) {
  envs::CartPoleSafe env(CartPoleContinuous());
  auto made = MakeLyapunovFilter(env, {});
  TS_CHECK(made.ok());
  Shield& shield = *made.value();
  envs::StepOutput out;
  out.Resize(env.spec());
  Eigen::VectorXf obs(4), proposed(1), action(1);
  core::Rng policy(42);
  double total = 0;
  for (int episode = 0; episode < episodes; ++episode) {
    env.Seed(100 + episode);
    env.Reset(obs);
    shield.Reset(env);
    do {
      proposed(0) = static_cast<float>(policy.Uniform(-1, 1));
      if (shielded) {
        ShieldOutcome outcome;
        TS_CHECK(shield.Filter(env, proposed, action, &outcome).ok());
      } else {
        action = proposed;
      }
      TS_CHECK(env.Step(action, out).ok());
    } while (!out.terminated && !out.truncated);
    total += env.episode_step();
  }
  return total / episodes;
}

TEST(LyapunovFilter, KeepsARandomPolicyBalancingFarLonger) {
  const int episodes = testing::Trials(10, 5);
  const double without = RandomPolicyEpisodeLength(false, episodes);
  const double with = RandomPolicyEpisodeLength(true, episodes);
  std::printf(
      "random policy on cartpole-safe, mean episode length over %d: %.1f without, "
      "%.1f with the lyapunov filter\n",
      episodes, without, with);
  EXPECT_GT(with, 5 * without);
  EXPECT_GT(with, 400);
}

TEST(LyapunovFilter, FilterDoesNotAllocate) {
  envs::CartPoleSafe env(CartPoleContinuous());
  auto made = MakeLyapunovFilter(env, {});
  ASSERT_TRUE(made.ok());
  Shield& shield = *made.value();
  Eigen::VectorXf obs(4), proposed(1), out(1);
  env.Seed(6);
  env.Reset(obs);
  // States near (mostly feasible) and far (the relaxed path), drawn before counting.
  core::Rng rng(13);
  constexpr int kCalls = 200;
  std::vector<std::array<double, 4>> states(kCalls);
  std::vector<float> actions(kCalls);
  for (int i = 0; i < kCalls; ++i) {
    const double r = i % 2 ? 0.05 : 1.0;
    for (double& v : states[i]) v = rng.Uniform(-r, r);
    actions[i] = static_cast<float>(rng.Uniform(-1, 1));
  }
  ShieldOutcome outcome;
  proposed(0) = actions[0];
  ASSERT_TRUE(shield.Filter(env, proposed, out, &outcome).ok());  // warm-up
  int ok = 0, infeasible = 0;
  const long before = g_news.load();
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  for (int i = 0; i < kCalls; ++i) {
    env.SetState(states[i].data());
    proposed(0) = actions[i];
    ok += shield.Filter(env, proposed, out, &outcome).ok();
    infeasible += outcome.infeasible;
  }
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  EXPECT_EQ(g_news.load() - before, 0);
  EXPECT_EQ(ok, kCalls);
  EXPECT_GT(infeasible, 0);  // both paths were exercised
}

}  // namespace
}  // namespace tailsafe::shields
