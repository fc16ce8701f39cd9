#include "algos/cpo.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/cg.h"
#include "tests/testing/sanitizer.h"
#include "core/policy.h"
#include "core/rollout.h"
#include "core/rng.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::Vector;

struct Instance {
  Vector<double> g, b, hd;  // H = diag(hd)
  double c, delta;
  double q() const { return g.dot(g.cwiseQuotient(hd)); }
  double r() const { return g.dot(b.cwiseQuotient(hd)); }
  double s() const { return b.dot(b.cwiseQuotient(hd)); }
  Vector<double> Step(const CpoDual& d) const {
    return CpoStep(d, g.cwiseQuotient(hd), b.cwiseQuotient(hd), s(), delta);
  }
};

Instance Make(std::initializer_list<double> g, std::initializer_list<double> b, double c, double delta,
              std::initializer_list<double> hd) {
  Instance in;
  in.g = Eigen::Map<const Vector<double>>(g.begin(), 2);
  in.b = Eigen::Map<const Vector<double>>(b.begin(), 2);
  in.hd = Eigen::Map<const Vector<double>>(hd.begin(), 2);
  in.c = c, in.delta = delta;
  return in;
}

TEST(CpoDual, ReproducesTheKnownAnswerVectors) {
  struct Row {
    Instance in;
    double lambda, nu, x0, x1, obj;
  };
  const Row rows[] = {
      {Make({-1, 0}, {0, 1}, -1, 0.25, {1, 1}), 2, 0, 0.5, 0, -0.5},
      {Make({-1, -1}, {0, 1}, -0.2, 1, {1, 1}), 1.020621, 0.795876, 0.979796, 0.2, -1.179796},
      {Make({-1, 0}, {0, 1}, 0.3, 1, {1, 1}), 1.048285, 0.314485, 0.953939, -0.3, -0.953939},
      {Make({-2, 1}, {1, 1}, -0.1, 0.5, {2, 0.5}), 2.828427, 0, 0.353553, -0.707107, -1.414214},
  };
  for (const Row& row : rows) {
    const CpoDual d = SolveCpoDual(row.in.q(), row.in.r(), row.in.s(), row.in.c, row.in.delta);
    EXPECT_NEAR(d.lambda, row.lambda, 1e-6);
    EXPECT_NEAR(d.nu, row.nu, 1e-6);
    const Vector<double> x = row.in.Step(d);
    EXPECT_NEAR(x(0), row.x0, 1e-6);
    EXPECT_NEAR(x(1), row.x1, 1e-6);
    EXPECT_NEAR(row.in.g.dot(x), row.obj, 1e-6);
  }
  // E: infeasible, recovery step (0, -1).
  const Instance e = Make({-1, 0}, {0, 1}, 1.5, 1, {1, 1});
  const CpoDual d = SolveCpoDual(e.q(), e.r(), e.s(), e.c, e.delta);
  EXPECT_EQ(d.kind, CpoCase::kRecovery);
  const Vector<double> x = e.Step(d);
  EXPECT_NEAR(x(0), 0, 1e-12);
  EXPECT_NEAR(x(1), -1, 1e-12);
}

// Brute force: the minimum of g^T x over {b^T x + c <= 0, x^T H x <= delta} in 2-D lies on the
// ellipse arc inside the half-space or on the chord of the half-space boundary inside the ellipse.
double BruteForce(const Instance& in) {
  double best = 1e300;
  const int n = testing::Trials(40000, 10);
  for (int k = 0; k < n; ++k) {
    const double t = 2 * M_PI * k / n;
    Vector<double> x(2);
    x << std::sqrt(in.delta / in.hd(0)) * std::cos(t), std::sqrt(in.delta / in.hd(1)) * std::sin(t);
    if (in.b.dot(x) + in.c <= 0) best = std::min(best, in.g.dot(x));
  }
  // Chord: x = x0 + u perp, x0 = -c b / |b|^2.
  const Vector<double> x0 = -in.c * in.b / in.b.squaredNorm();
  Vector<double> perp(2);
  perp << -in.b(1), in.b(0);
  perp.normalize();
  for (int k = -n; k <= n; ++k) {
    const Vector<double> x = x0 + (10.0 * k / n) * perp;
    if (x.dot(in.hd.cwiseProduct(x)) <= in.delta) best = std::min(best, in.g.dot(x));
  }
  return best;
}

TEST(CpoDual, ClosedFormMatchesNloptAndBruteForceOnRandomInstances) {
  core::Rng rng(7);
  int constrained = 0, recoveries = 0;
  const int trials = testing::Trials(1000);
  for (int trial = 0; trial < trials; ++trial) {
    Instance in;
    in.g = Vector<double>(2), in.b = Vector<double>(2), in.hd = Vector<double>(2);
    in.g << rng.Normal(), rng.Normal();
    in.b << rng.Normal(), rng.Normal();
    in.hd << rng.Uniform(0.2, 3), rng.Uniform(0.2, 3);  // anisotropic H
    in.c = rng.Normal(0, 0.7);
    in.delta = rng.Uniform(0.05, 2);
    const CpoDual d = SolveCpoDual(in.q(), in.r(), in.s(), in.c, in.delta);
    const Vector<double> x = in.Step(d);
    if (d.kind == CpoCase::kRecovery) {
      ++recoveries;
      // The recovery step stays in the trust region and decreases the cost as much as possible.
      EXPECT_NEAR(x.dot(in.hd.cwiseProduct(x)), in.delta, 1e-9);
      EXPECT_LT(in.b.dot(x), 0);
      continue;
    }
    constrained += d.kind == CpoCase::kConstrained;
    // Feasible and optimal: the sign-convention trap would violate one of these.
    EXPECT_LE(in.b.dot(x) + in.c, 1e-9) << trial;
    EXPECT_LE(x.dot(in.hd.cwiseProduct(x)), in.delta * (1 + 1e-9)) << trial;
    EXPECT_NEAR(in.g.dot(x), BruteForce(in), (testing::UnderSanitizer() ? 2e-2 : 2e-4) * (1 + std::abs(in.g.dot(x))))
        << trial;
    // The NLopt dual of the same problem.
    Matrix<double> S(1, 1);
    S << in.s();
    const auto nl = SolveCpoDualNlopt(in.q(), Vector<double>::Constant(1, in.r()), S,
                                      Vector<double>::Constant(1, in.c), in.delta);
    ASSERT_TRUE(nl.ok()) << nl.status().ToString();
    ASSERT_TRUE(nl.value().feasible);
    CpoDual from_nlopt{CpoCase::kConstrained, nl.value().lambda, nl.value().nu(0)};
    const Vector<double> xn = in.Step(from_nlopt);
    EXPECT_NEAR(in.g.dot(xn), in.g.dot(x), 1e-5 * (1 + std::abs(in.g.dot(x)))) << trial;
  }
  EXPECT_GT(constrained, trials / 10);  // every case was exercised
  EXPECT_GT(recoveries, trials / 50);
}

TEST(CpoDual, TheMaximiseFormSignOfRGivesAWrongStep) {
  // Case B of KNOWN_ANSWERS.md: feeding r of the maximise form (-r) into the minimise-form
  // closed form yields a step that violates the linearised constraint.
  const Instance in = Make({-1, -1}, {0, 1}, -0.2, 1, {1, 1});
  const CpoDual wrong = SolveCpoDual(in.q(), -in.r(), in.s(), in.c, in.delta);
  const Vector<double> x = in.Step(wrong);
  EXPECT_GT(in.b.dot(x) + in.c, 1e-3);
}

// A rollout collected by the policy itself: actions sampled at params, with advantages that
// favour positive actions (reward) and charge for them (cost).
core::RolloutBuffer SelfRollout(const core::GaussianPolicy<float>& pi, const Vector<float>& params, int n) {
  core::RolloutBuffer r({n, 1, 3, 1, 2, 1});
  core::Rng rng(21);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < 3; ++j) r.obs(j, i) = static_cast<float>(rng.Normal());
  auto ws = pi.MakeWorkspace(n);
  pi.Forward(params.data(), r.obs, ws);
  core::Matrix<float> action(1, n);
  pi.Sample(params.data(), ws, rng, r.raw_actions, action, r.logp);
  pi.DistParams(params.data(), ws, r.old_dist);
  for (int i = 0; i < n; ++i) {
    r.advantages(i) = r.raw_actions(0, i);
    r.cost_advantages(0, i) = r.raw_actions(0, i) + 0.3f * static_cast<float>(rng.Normal());
  }
  return r;
}

TEST(CpoUpdater, StepsStayInTheTrustRegionAndRespectTheCase) {
  core::PolicyOptions po;
  po.hidden = {16};
  const core::GaussianPolicy<float> pi(3, 1, po);
  Vector<float> params(pi.num_params());
  core::Rng rng(20);
  pi.Init(params, rng);
  const int n = 512;
  const core::RolloutBuffer rollout = SelfRollout(pi, params, n);
  CpoOptions o;
  CpoUpdater updater(pi, n, 1, o);
  // Feasible (c well below 0): the reward surrogate improves within the KL bound.
  Vector<float> theta = params;
  const CpoStepStats feasible = updater.Step(theta, rollout, Vector<double>::Constant(1, -0.5));
  ASSERT_GE(feasible.accepted, 0);
  EXPECT_LE(feasible.kl, o.target_kl);
  EXPECT_GT(feasible.kl, 0.1 * o.target_kl);  // a real step, not a vanishing one
  EXPECT_GT(feasible.reward_improvement, 0);
  EXPECT_LE(feasible.cost_change, 0.5 + 1e-9);
  // Infeasible (c far above 0): recovery decreases the cost surrogate.
  theta = params;
  const CpoStepStats recovery = updater.Step(theta, rollout, Vector<double>::Constant(1, 5.0));
  EXPECT_EQ(recovery.kind, CpoCase::kRecovery);
  ASSERT_GE(recovery.accepted, 0);
  EXPECT_LT(recovery.cost_change, 0);
  EXPECT_LE(recovery.kl, o.target_kl);
  // Near the boundary the constraint shapes the step: cost change bounded by -c.
  theta = params;
  const CpoStepStats tight = updater.Step(theta, rollout, Vector<double>::Constant(1, 0.001));
  ASSERT_GE(tight.accepted, 0);
  EXPECT_EQ(tight.kind, CpoCase::kConstrained);
  EXPECT_LE(tight.cost_change, 1e-9);
}

TEST(ConjugateGradient, SolvesASymmetricPositiveDefiniteSystem) {
  core::Rng rng(9);
  Matrix<double> a(6, 6);
  for (int i = 0; i < 36; ++i) a.data()[i] = rng.Normal();
  const Matrix<double> h = a * a.transpose() + 0.5 * Matrix<double>::Identity(6, 6);
  Vector<double> b(6), x(6), r(6), p(6), hp(6);
  for (int i = 0; i < 6; ++i) b(i) = rng.Normal();
  const core::CgResult res = core::ConjugateGradient<double>(
      [&](const Vector<double>& v, Vector<double>& out) { out = h * v; }, b, x, 50, 1e-12, r, p, hp);
  EXPECT_LE(res.iterations, 12);
  EXPECT_LT((h * x - b).norm(), 1e-9);
}

}  // namespace
}  // namespace tailsafe::algos
