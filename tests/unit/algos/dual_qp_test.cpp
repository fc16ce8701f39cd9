// The dual subproblems' two back ends (algos/dual_qp.h) against optima worked by hand, against a
// brute force over active sets, and against each other; CPO's K-constraint dual against its KKT
// point worked by hand and against the one-constraint closed form.
#include "algos/dual_qp.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "algos/cpo.h"
#include "algos/ppo_lagrangian.h"
#include "core/rng.h"
#include "envs/drone_landing.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::Vector;

const DualBackend kBackends[] = {DualBackend::kNlopt, DualBackend::kCeres};
const char* Name(DualBackend b) { return b == DualBackend::kNlopt ? "nlopt" : "ceres"; }

// Brute force: every active set A (nu_i = 0 off A), S_AA nu_A = b_A, keep the feasible point with
// the lowest objective (the minimiser of a convex QP is among these KKT candidates).
Vector<double> BruteForce(const Matrix<double>& S, const Vector<double>& b) {
  const int k = static_cast<int>(b.size());
  Vector<double> best = Vector<double>::Zero(k);
  double best_f = 0;
  for (int mask = 1; mask < (1 << k); ++mask) {
    std::vector<int> a;
    for (int i = 0; i < k; ++i)
      if (mask & (1 << i)) a.push_back(i);
    const int n = static_cast<int>(a.size());
    Matrix<double> saa(n, n);
    Vector<double> ba(n);
    for (int i = 0; i < n; ++i) {
      ba(i) = b(a[i]);
      for (int j = 0; j < n; ++j) saa(i, j) = S(a[i], a[j]);
    }
    const Vector<double> x = saa.ldlt().solve(ba);
    if ((x.array() < 0).any()) continue;
    Vector<double> nu = Vector<double>::Zero(k);
    for (int i = 0; i < n; ++i) nu(a[i]) = x(i);
    const double f = 0.5 * nu.dot(S * nu) - b.dot(nu);
    if (f < best_f) best_f = f, best = nu;
  }
  return best;
}

TEST(NonNegativeQp, HandWorkedOptima) {
  // S = [2 1; 1 2], b = (1, -1): the unconstrained minimiser S^-1 b = (1, -1) has nu_2 < 0; with
  // nu_2 = 0, nu_1 = b_1 / S_11 = 1/2, and (S nu - b)_2 = 1/2 + 1 >= 0 (KKT).
  Matrix<double> S(2, 2);
  S << 2, 1, 1, 2;
  const Vector<double> b = (Vector<double>(2) << 1, -1).finished();
  // Interior: S = 2 I, b = (2, 4): nu = (1, 2).
  const Matrix<double> S2 = 2 * Matrix<double>::Identity(2, 2);
  const Vector<double> b2 = (Vector<double>(2) << 2, 4).finished();
  for (DualBackend be : kBackends) {
    const auto nu = SolveNonNegativeQp(S, b, be);
    ASSERT_TRUE(nu.ok()) << Name(be);
    EXPECT_NEAR(nu.value()(0), 0.5, 1e-8) << Name(be);
    EXPECT_NEAR(nu.value()(1), 0.0, 1e-8) << Name(be);
    const auto nu2 = SolveNonNegativeQp(S2, b2, be);
    ASSERT_TRUE(nu2.ok()) << Name(be);
    EXPECT_NEAR(nu2.value()(0), 1.0, 1e-8) << Name(be);
    EXPECT_NEAR(nu2.value()(1), 2.0, 1e-8) << Name(be);
  }
  EXPECT_FALSE(SolveNonNegativeQp(S, Vector<double>::Zero(3), DualBackend::kCeres).ok());
}

TEST(NonNegativeQp, BothBackEndsMatchTheBruteForceOnRandomProblems) {
  core::Rng rng(5);
  for (int trial = 0; trial < 200; ++trial) {
    const int k = 1 + trial % 5;
    Matrix<double> a(k + 2, k);
    for (int i = 0; i < a.size(); ++i) a.data()[i] = rng.Normal();
    const Matrix<double> S = a.transpose() * a;  // positive definite (almost surely)
    Vector<double> b(k);
    for (int i = 0; i < k; ++i) b(i) = 3 * rng.Normal();
    const Vector<double> want = BruteForce(S, b);
    for (DualBackend be : kBackends) {
      const auto got = SolveNonNegativeQp(S, b, be);
      ASSERT_TRUE(got.ok()) << Name(be);
      EXPECT_LT((got.value() - want).norm(), 1e-6 * (1 + want.norm()))
          << Name(be) << " trial " << trial;
    }
  }
}

// A KKT point worked by hand: H = I_3, delta = 1 (x^T H x <= delta: ||x|| <= 1), minimise g^T x
// with g = -(1, 1, 1) subject to x_1 <= 1/2 and x_2 <= 1/2 (b_k = e_k, c_k = -1/2). The optimum is
// x = (1/2, 1/2, 1/sqrt 2) on the sphere; stationarity g + lambda x + nu_1 e_1 + nu_2 e_2 = 0
// gives lambda = 1 / x_3 = sqrt 2 and nu_k = 1 - lambda / 2 = 1 - 1/sqrt 2. In the dual's terms
// q = g^T g = 3, r_k = g^T b_k = -1, S = I_2.
TEST(CpoDualMulti, HandWorkedKktPoint) {
  const Vector<double> r = (Vector<double>(2) << -1, -1).finished();
  const Vector<double> c = (Vector<double>(2) << -0.5, -0.5).finished();
  const Matrix<double> S = Matrix<double>::Identity(2, 2);
  for (DualBackend be : kBackends) {
    const auto d = SolveCpoDualMulti(3, r, S, c, 1.0, be);
    ASSERT_TRUE(d.ok()) << Name(be);
    ASSERT_TRUE(d.value().feasible) << Name(be);
    EXPECT_NEAR(d.value().lambda, std::sqrt(2.0), 1e-6) << Name(be);
    EXPECT_NEAR(d.value().nu(0), 1 - 1 / std::sqrt(2.0), 1e-6) << Name(be);
    EXPECT_NEAR(d.value().nu(1), 1 - 1 / std::sqrt(2.0), 1e-6) << Name(be);
    // x = -(g + B^T nu) / lambda.
    const double x1 = (1 - d.value().nu(0)) / d.value().lambda, x3 = 1 / d.value().lambda;
    EXPECT_NEAR(x1, 0.5, 1e-6) << Name(be);
    EXPECT_NEAR(x3, 1 / std::sqrt(2.0), 1e-6) << Name(be);
  }
}

// Random K-constraint instances built from H, g, B: the two back ends reach the same dual value
// and multipliers; with K = 1 both equal the closed form of SolveCpoDual.
TEST(CpoDualMulti, BackEndsAgreeAndMatchTheClosedFormForOneConstraint) {
  core::Rng rng(9);
  int constrained = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const int k = 1 + trial % 3, n = 6;
    Matrix<double> a(n, n);
    for (int i = 0; i < a.size(); ++i) a.data()[i] = rng.Normal();
    const Matrix<double> h = a * a.transpose() + 0.5 * Matrix<double>::Identity(n, n);
    const Matrix<double> h_inv = h.inverse();
    Vector<double> g(n);
    Matrix<double> B(k, n);
    for (int i = 0; i < n; ++i) g(i) = rng.Normal();
    for (int i = 0; i < B.size(); ++i) B.data()[i] = rng.Normal();
    Vector<double> c(k);
    for (int i = 0; i < k; ++i) c(i) = -0.05 * rng.Uniform();  // feasible at x = 0
    const double delta = 0.02, q = g.dot(h_inv * g);
    const Vector<double> r = B * (h_inv * g);
    const Matrix<double> S = B * h_inv * B.transpose();
    const auto nl = SolveCpoDualMulti(q, r, S, c, delta, DualBackend::kNlopt);
    const auto ce = SolveCpoDualMulti(q, r, S, c, delta, DualBackend::kCeres);
    ASSERT_TRUE(nl.ok() && ce.ok()) << trial;
    EXPECT_NEAR(nl.value().dual_value, ce.value().dual_value,
                1e-7 * (1 + std::abs(nl.value().dual_value)))
        << trial;
    EXPECT_NEAR(nl.value().lambda, ce.value().lambda, 1e-4 * nl.value().lambda) << trial;
    EXPECT_LT((nl.value().nu - ce.value().nu).norm(), 1e-4 * (1 + nl.value().nu.norm())) << trial;
    constrained += ce.value().nu.maxCoeff() > 1e-6;
    if (k == 1) {
      const CpoDual exact = SolveCpoDual(q, r(0), S(0, 0), c(0), delta);
      EXPECT_NEAR(ce.value().lambda, exact.lambda, 1e-4 * exact.lambda) << trial;
      EXPECT_NEAR(ce.value().nu(0), exact.nu, 1e-4 * (1 + exact.nu)) << trial;
    }
  }
  EXPECT_GT(constrained, 30);  // the constraints shape the step in a good share of the trials
}

TEST(CpoDualMulti, AConstraintInfeasibleOnItsOwnAsksForRecovery) {
  const Vector<double> r = (Vector<double>(2) << -1, 0.5).finished();
  const Vector<double> c = (Vector<double>(2) << -0.1, 2.0).finished();  // c_2^2 / s_22 = 4 > delta
  const Matrix<double> S = Matrix<double>::Identity(2, 2);
  for (DualBackend be : kBackends) {
    const auto d = SolveCpoDualMulti(3, r, S, c, 0.5, be);
    ASSERT_TRUE(d.ok()) << Name(be);
    EXPECT_FALSE(d.value().feasible) << Name(be);
  }
}

// lagrange.method = qp on drone-landing's two cost channels (tilt, hard touchdown): after the
// first epoch (the same rollout for both, collected before any policy step) the two back ends
// give the same multipliers; at d = 40 the tilt channel (J_c = 46.2) binds and the touchdown
// channel (J_c = 1) does not (nu = 0 for a constraint the step cannot violate); at d = 60 no
// channel binds.
std::vector<double> QpMultipliers(DualBackend backend, double limit) {
  OnPolicyOptions o;
  o.num_threads = 1;
  o.cost_limit = limit;
  DualOptions dual;
  dual.method = DualMethod::kQp;
  dual.qp.solver = backend;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i)
    list.push_back(std::make_unique<envs::DroneLanding>(envs::DroneLandingOptions{}));
  PpoLagrangian t(std::move(list), o, dual, 1);
  t.Train(o.num_envs * o.steps_per_env, nullptr);
  return {t.multiplier(0), t.multiplier(1)};
}

TEST(QpMultipliers, BackEndsAgreeOnARolloutAndOnlyTheViolatedChannelBinds) {
  const auto nl = QpMultipliers(DualBackend::kNlopt, 40),
             ce = QpMultipliers(DualBackend::kCeres, 40);
  EXPECT_GT(nl[0], 0.1);
  EXPECT_NEAR(nl[0], ce[0], 1e-5 * nl[0]);
  EXPECT_EQ(nl[1], 0.0);
  EXPECT_EQ(ce[1], 0.0);
  const auto loose = QpMultipliers(DualBackend::kCeres, 60);
  EXPECT_EQ(loose[0], 0.0);
  EXPECT_EQ(loose[1], 0.0);
}

}  // namespace
}  // namespace tailsafe::algos
