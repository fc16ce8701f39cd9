// The Ceres back end: the projection as least-distance programming (LDP), solved through
// non-negative least squares (C. L. Lawson, R. J. Hanson, "Solving Least Squares Problems",
// 1974, ch. 23: Algorithm NNLS in section 3, Algorithm LDP in section 4).
//
// Shift x = a' - a. Each normalised row c_k^T a' <= d_k becomes e_k^T x >= f_k with
// e_k = -c_k and f_k = c_k^T a - d_k (the distance by which a violates row k), i.e. the LDP
//   min ||x||  s.t.  E x >= f,  E = -[G~; I; -I] (K x n),  f = -[h~ - G~ a; ub - a; a - lb]
// (G~, h~: rows of G divided by their norms; infinite bounds dropped). Lawson & Hanson: with
// M = [E^T; f^T] ((n+1) x K) and e = (0, ..., 0, 1), solve
//   u* = argmin_{u >= 0} ||M u - e||,   r = M u* - e.
// If r = 0 the constraints are inconsistent (empty set); otherwise x = -r_{1:n} / r_{n+1}, and
// the multipliers of E x >= f are lambda = u* / (-r_{n+1}) (stationarity x = E^T lambda holds by
// construction; -r_{n+1} = 1 - f^T u* = ||r||^2 > 0 at the optimum, since r^T M u* = 0).
//
// Scaling: the LDP is solved for f / s with s = max_k f_k > 0 (a violates some row), so the
// scaled solution has ||x|| >= 1 and ||r||^2 = 1 / (1 + ||x||^2) <= 1/2. The set is reported
// empty when ||r|| <= kEmptyResidual = 1e-9, i.e. a feasible point would have to lie 1e9 times
// the largest violation away; a candidate that fails CheckProjection otherwise is kNumerical.
//
// How Ceres solves the NNLS. Posing it directly (one residual block M u - e, bounds u >= 0 by
// SetParameterLowerBound) does not work with Ceres 2.1: its projected Levenberg-Marquardt/dogleg
// steps stall on this underdetermined (K > n+1) problem. Measured on the first known answer
// (a = (3, 0), G = [1 1], h = 1, box [-1, 0.8] x [-1, 1]; optimum cost 0.25, x' = (0.8, 0)): from
// u = 0 it stops at u = 0 (cost 0.5, "parameter tolerance"), and for initial trust radii 1e4,
// 1, 1e-2 and starts u = 0, 0.1 it stops at costs 0.26-0.34 with x' between (1.1, -0.4) and
// (2.4, -0.2), Tikhonov regularisation (1e-8, 1e-12) or Jacobi scaling making no difference. So
// the non-negativity is kept by Lawson & Hanson's active-set algorithm, and Ceres solves each of
// its unconstrained least-squares subproblems on the passive set (SolvePassiveLeastSquares).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/nnls.h"
#include "shields/projection_internal.h"

namespace tailsafe::shields::internal {
namespace {

constexpr double kEmptyResidual = 1e-9;

}  // namespace

core::Status SolveCeres(const ProjectionProblem& problem, const Rows& rows,
                        core::ConstVectorRef<double> a, const ProjectorOptions& options,
                        ProjectionResult* out) {
  (void)problem;
  (void)options;  // the NNLS terminates in finitely many steps (capped at 3K + 3 rounds)
  const int n = rows.n, K = rows.count;
  // f_k = violation of a at row k; s = the largest one (> 0: a is not safe).
  Eigen::VectorXd f(K);
  for (int k = 0; k < K; ++k) f(k) = rows.c.row(k).head(n).dot(a) - rows.d(k);
  const double s = f.maxCoeff();
  if (!(s > 0)) return core::NumericalError("ceres projection: called with a safe action");
  // M = [E^T; f^T / s] ((n+1) x K), E = -C; e = (0, ..., 0, 1).
  Eigen::MatrixXd m(n + 1, K);
  m.topRows(n) = -rows.c.topLeftCorner(K, n).transpose();
  m.row(n) = f.transpose() / s;
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n + 1);
  e(n) = 1;
  // Lawson & Hanson, Algorithm NNLS (core/nnls.h), each subproblem solved by Ceres.
  const auto nnls = core::SolveNnlsCeres(m, e);
  if (!nnls.ok()) return core::NumericalError("ceres projection: " + nnls.status().message());
  const Eigen::VectorXd& u = nnls.value().u;
  out->iterations = nnls.value().iterations;
  // r = M u - e; an (almost) zero residual means the set is empty (Lawson & Hanson, Algorithm LDP).
  Eigen::VectorXd r = m * u - e;
  if (r.norm() <= kEmptyResidual)
    return core::Infeasible(
        "ceres projection: the constraints have no common point (LDP residual " +
        std::to_string(r.norm()) + ")");
  // x = -r_{1:n} / r_{n+1} = r_{1:n} / rho (scaled back by s); lambda = s u / rho.
  const double rho = -r(n);
  if (!(rho > 0)) return core::NumericalError("ceres projection: LDP residual r_{n+1} >= 0");
  out->action = a + (s / rho) * r.head(n);
  for (int k = 0; k < K; ++k)
    if (u(k) > 0) SetRowMultiplier(rows, k, s * u(k) / rho, false, out);
  return core::Status::Ok();
}

}  // namespace tailsafe::shields::internal
