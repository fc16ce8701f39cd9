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
#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "shields/projection_internal.h"

namespace tailsafe::shields::internal {
namespace {

constexpr double kEmptyResidual = 1e-9;

// r(u) = M u - e, a linear residual with the constant Jacobian M.
class NnlsResidual final : public ceres::CostFunction {
 public:
  explicit NnlsResidual(const Eigen::MatrixXd& m) : m_(m) {
    set_num_residuals(static_cast<int>(m.rows()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(m.cols()));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Index rows = m_.rows(), cols = m_.cols();
    const Eigen::Map<const Eigen::VectorXd> u(parameters[0], cols);
    Eigen::Map<Eigen::VectorXd> r(residuals, rows);
    r.noalias() = m_ * u;
    r(rows - 1) -= 1.0;
    if (jacobians != nullptr && jacobians[0] != nullptr)
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          jacobians[0], rows, cols) = m_;
    return true;
  }

 private:
  const Eigen::MatrixXd& m_;  // ((n+1) x K)
};

// Lawson & Hanson's least-squares subproblem on the passive columns, solved by Ceres:
// v = argmin ||M_P v - e||. The problem is linear, so one Levenberg-Marquardt step with the
// largest trust region (damping 1e-16 relative: a Gauss-Newton step by dense QR) solves it and a
// second one removes rounding; more iterations only produce "invalid steps" at the optimum
// (zero gradient), after which Ceres reports the solution unusable. Measured on 2000 random
// (n+1) x k subproblems: relative error <= 1.3e-12 (one step: 1.5e-9; trust radius 1e12: 1e-8).
bool SolvePassiveLeastSquares(const Eigen::MatrixXd& mp, Eigen::VectorXd* v, int* iterations) {
  v->setZero(mp.cols());
  NnlsResidual residual(mp);
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem ls(problem_options);
  ls.AddResidualBlock(&residual, nullptr, v->data());
  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.initial_trust_region_radius = 1e16;
  solver.max_trust_region_radius = 1e16;
  solver.logging_type = ceres::SILENT;
  solver.num_threads = 1;
  solver.max_num_iterations = 2;
  solver.function_tolerance = 1e-16;
  solver.gradient_tolerance = 1e-16;
  solver.parameter_tolerance = 1e-16;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &ls, &summary);
  *iterations += static_cast<int>(summary.iterations.size());
  return summary.IsSolutionUsable();
}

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
  // Lawson & Hanson, Algorithm NNLS (ch. 23): u >= 0 kept by the active-set logic, each
  // least-squares subproblem on the passive set P solved by Ceres.
  Eigen::VectorXd u = Eigen::VectorXd::Zero(K), v, w;
  std::vector<int> passive;
  std::vector<bool> in_p(static_cast<std::size_t>(K), false), skip(static_cast<std::size_t>(K));
  const Eigen::VectorXd col_norm = m.colwise().norm().transpose();
  int iterations = 0, rounds = 0;
  Eigen::MatrixXd mp;
  for (; rounds < 3 * K + 3; ++rounds) {
    // Dual vector w = M^T (e - M u); the most positive w_k on the zero set enters P.
    w = m.transpose() * (e - m * u);
    int enter = -1;
    for (int k = 0; k < K; ++k)
      if (!in_p[k] && !skip[k] && w(k) > 1e-12 * col_norm(k) && (enter < 0 || w(k) > w(enter)))
        enter = k;
    if (enter < 0) break;
    in_p[enter] = true;
    passive.push_back(enter);
    for (int inner = 0;; ++inner) {
      mp.resize(n + 1, static_cast<Eigen::Index>(passive.size()));
      for (std::size_t c = 0; c < passive.size(); ++c) mp.col(c) = m.col(passive[c]);
      if (!SolvePassiveLeastSquares(mp, &v, &iterations))
        return core::NumericalError("ceres projection: a least-squares subproblem failed");
      if (inner > 3 * K + 3) return core::NumericalError("ceres projection: NNLS did not converge");
      bool positive = true;
      for (std::size_t c = 0; c < passive.size(); ++c) positive = positive && v(c) > 0;
      if (positive) {
        for (std::size_t c = 0; c < passive.size(); ++c) u(passive[c]) = v(c);
        break;
      }
      if (inner == 0 && v(static_cast<Eigen::Index>(passive.size()) - 1) <= 0) {
        // Rounding: the entering column does not help after all (L & H's safeguard).
        in_p[enter] = false;
        passive.pop_back();
        skip[enter] = true;
        break;
      }
      // Move from u towards v until a passive coordinate reaches zero; it leaves P.
      double alpha = 1;
      for (std::size_t c = 0; c < passive.size(); ++c)
        if (v(c) <= 0) alpha = std::min(alpha, u(passive[c]) / (u(passive[c]) - v(c)));
      for (std::size_t c = 0; c < passive.size(); ++c)
        u(passive[c]) += alpha * (v(c) - u(passive[c]));
      std::vector<int> kept;
      for (int k : passive) {
        if (u(k) <= 1e-15) {
          u(k) = 0;
          in_p[k] = false;
        } else {
          kept.push_back(k);
        }
      }
      passive.swap(kept);
    }
    if (enter >= 0 && in_p[enter]) std::fill(skip.begin(), skip.end(), false);
  }
  out->iterations = iterations;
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
