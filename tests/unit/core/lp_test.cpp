#include "core/lp.h"

#include <gtest/gtest.h>

#include "core/rng.h"

namespace tailsafe::core {
namespace {

TEST(SolveLp, TextbookProblem) {
  // max 3x + 5y s.t. x <= 4, 2y <= 12, 3x + 2y <= 18: optimum (2, 6), value 36
  // (Hillier & Lieberman's Wyndor Glass example).
  LinearProgram lp;
  lp.c = (Vector<double>(2) << 3, 5).finished();
  lp.a_ub = (Matrix<double>(3, 2) << 1, 0, 0, 2, 3, 2).finished();
  lp.b_ub = (Vector<double>(3) << 4, 12, 18).finished();
  const auto r = SolveLp(lp);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NEAR(r.value().x(0), 2, 1e-12);
  EXPECT_NEAR(r.value().x(1), 6, 1e-12);
  EXPECT_NEAR(r.value().objective, 36, 1e-12);
}

TEST(SolveLp, EqualitiesAndNegativeRightHandSides) {
  // max -x - y s.t. x + y = 1, x - y <= -0.5 (so y >= x + 0.5): optimum value -1 on the segment
  // with y >= 0.75; any optimal point satisfies both constraints.
  LinearProgram lp;
  lp.c = (Vector<double>(2) << -1, -1).finished();
  lp.a_eq = (Matrix<double>(1, 2) << 1, 1).finished();
  lp.b_eq = (Vector<double>(1) << 1).finished();
  lp.a_ub = (Matrix<double>(1, 2) << 1, -1).finished();
  lp.b_ub = (Vector<double>(1) << -0.5).finished();
  const auto r = SolveLp(lp);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r.value().objective, -1, 1e-12);
  EXPECT_NEAR(r.value().x.sum(), 1, 1e-12);
  EXPECT_LE(r.value().x(0) - r.value().x(1), -0.5 + 1e-12);
}

TEST(SolveLp, ReportsInfeasibleAndUnbounded) {
  LinearProgram infeasible;
  infeasible.c = (Vector<double>(1) << 1).finished();
  infeasible.a_eq = (Matrix<double>(1, 1) << 1).finished();
  infeasible.b_eq = (Vector<double>(1) << 2).finished();
  infeasible.a_ub = (Matrix<double>(1, 1) << 1).finished();
  infeasible.b_ub = (Vector<double>(1) << 1).finished();
  const auto a = SolveLp(infeasible);
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.status().message().find("infeasible"), std::string::npos);
  LinearProgram unbounded;
  unbounded.c = (Vector<double>(2) << 1, 0).finished();
  unbounded.a_ub = (Matrix<double>(1, 2) << 0, 1).finished();
  unbounded.b_ub = (Vector<double>(1) << 1).finished();
  const auto b = SolveLp(unbounded);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("unbounded"), std::string::npos);
}

TEST(SolveLp, MatchesBruteForceOverVerticesOnRandomProblems) {
  // max c^T x over {x >= 0, A x <= b} in 2-D with b > 0: the optimum is at a vertex; enumerate
  // the pairwise intersections of the constraint lines (including the axes).
  Rng rng(4);
  for (int trial = 0; trial < 50; ++trial) {
    LinearProgram lp;
    lp.c = Vector<double>(2);
    lp.c << rng.Uniform(-1, 2), rng.Uniform(-1, 2);
    lp.a_ub = Matrix<double>(4, 2);
    lp.b_ub = Vector<double>(4);
    for (int i = 0; i < 4; ++i) {
      lp.a_ub(i, 0) = rng.Uniform(0.1, 2), lp.a_ub(i, 1) = rng.Uniform(0.1, 2);
      lp.b_ub(i) = rng.Uniform(0.5, 3);
    }
    Matrix<double> lines(6, 3);  // a x + b y = c
    for (int i = 0; i < 4; ++i) lines.row(i) << lp.a_ub(i, 0), lp.a_ub(i, 1), lp.b_ub(i);
    lines.row(4) << 1, 0, 0;
    lines.row(5) << 0, 1, 0;
    double best = -1e300;
    for (int i = 0; i < 6; ++i)
      for (int j = i + 1; j < 6; ++j) {
        const double det = lines(i, 0) * lines(j, 1) - lines(i, 1) * lines(j, 0);
        if (std::abs(det) < 1e-12) continue;
        const double x = (lines(i, 2) * lines(j, 1) - lines(i, 1) * lines(j, 2)) / det;
        const double y = (lines(i, 0) * lines(j, 2) - lines(i, 2) * lines(j, 0)) / det;
        if (x < -1e-12 || y < -1e-12) continue;
        if (((lp.a_ub * Eigen::Vector2d(x, y)) - lp.b_ub).maxCoeff() > 1e-9) continue;
        best = std::max(best, lp.c(0) * x + lp.c(1) * y);
      }
    const auto r = SolveLp(lp);
    ASSERT_TRUE(r.ok());
    EXPECT_NEAR(r.value().objective, best, 1e-9) << trial;
  }
}

}  // namespace
}  // namespace tailsafe::core
