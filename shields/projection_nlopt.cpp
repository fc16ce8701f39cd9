// The NLopt back end: SLSQP (D. Kraft, "A software package for sequential quadratic
// programming", DFVLR-FB 88-28, 1988) through NLopt's C API, which reports signed result codes
// and never throws (no exception may cross a C callback; the callbacks below do only
// arithmetic on plain arrays).
//
//   minimise 1/2 ||x - a||^2   s.t.  c_k^T x - d_k <= 0 (rows of G, normalised),  lb <= x <= ub.
//
// With this scaling the objective's Hessian is I, the initial quasi-Newton matrix of SLSQP, so
// its first QP subproblem is (P) itself and it converges in a few iterations.
//
// NLopt 2.7.1 caveats (SLSQP may report success while infeasible and COBYLA may not return its
// optimum, fixed in NLopt 2.8 / 2.9 per its NEWS) and how they are handled:
//  - the start point must lie inside the bounds: x0 = clip(a, lb, ub);
//  - SLSQP may report success at an infeasible point, and its NLOPT_ROUNDOFF_LIMITED result is
//    often usable: every returned x is re-checked (CheckProjection) whatever the result code, with
//    the multipliers, which NLopt does not expose, recovered by NNLS (Lawson & Hanson 1974, ch. 23,
//    Algorithm NNLS) over the rows within the KKT tolerance of being active:
//      min_{y >= 0} || sum_k y_k c_k - (a - x) ||;
//  - an empty set shows up as a generic failure, so when the check fails emptiness is decided by
//    an independent LP (core::SolveLp, simplex): maximise the common margin t of all rows,
//      max t  s.t.  c_k^T x + t <= d_k,  t <= 1,
//    the set is empty iff t* < -feasibility_tolerance (1 + ||a||_inf). If it is not empty, SLSQP is
//    restarted from the LP's point (inside the set, the easier start); a second failure is
//    kNumerical.
#include <nlopt.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/lp.h"
#include "shields/projection_internal.h"

namespace tailsafe::shields::internal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// SLSQP works in shifted, scaled variables y = (x - a) / s, s = the largest violation of a, so
// that the solution has norm O(1) whatever the scale of a (unscaled, SLSQP stops at a point
// 1e-3 infeasible and far from optimal for |a| ~ 1e4 in the tests).
struct SlsqpData {
  const Rows* rows;
  const double* rhs;  // (g_count) (d_k - c_k^T a) / s
};

// 1/2 ||y||^2 and its gradient y.
double Objective(unsigned n, const double* y, double* grad, void* data) {
  (void)data;
  double f = 0;
  for (unsigned i = 0; i < n; ++i) {
    f += 0.5 * y[i] * y[i];
    if (grad != nullptr) grad[i] = y[i];
  }
  return f;
}

// result_k = c_k^T y - rhs_k <= 0 for the rows of G; grad is (m x n) row-major.
void Constraints(unsigned m, double* result, unsigned n, const double* y, double* grad,
                 void* data) {
  const auto* d = static_cast<const SlsqpData*>(data);
  for (unsigned k = 0; k < m; ++k) {
    double s = -d->rhs[k];
    for (unsigned i = 0; i < n; ++i) {
      s += d->rows->c(k, i) * y[i];
      if (grad != nullptr) grad[k * n + i] = d->rows->c(k, i);
    }
    result[k] = s;
  }
}

struct OptDeleter {
  void operator()(nlopt_opt opt) const { nlopt_destroy(opt); }
};
using OptHandle = std::unique_ptr<std::remove_pointer_t<nlopt_opt>, OptDeleter>;

// One SLSQP run from y (inside the bounds); y receives the last iterate and *evaluations is
// incremented by the objective evaluations. Returns NLopt's code.
nlopt_result RunSlsqp(const Rows& rows, const std::vector<double>& rhs,
                      const std::vector<double>& lb, const std::vector<double>& ub,
                      int max_evaluations, std::vector<double>* y, int* evaluations) {
  const unsigned n = static_cast<unsigned>(rows.n);
  OptHandle opt(nlopt_create(NLOPT_LD_SLSQP, n));
  if (!opt) return NLOPT_OUT_OF_MEMORY;
  SlsqpData data{&rows, rhs.data()};
  nlopt_set_lower_bounds(opt.get(), lb.data());
  nlopt_set_upper_bounds(opt.get(), ub.data());
  nlopt_set_min_objective(opt.get(), Objective, &data);
  if (rows.g_count > 0)
    nlopt_add_inequality_mconstraint(opt.get(), static_cast<unsigned>(rows.g_count), Constraints,
                                     &data, nullptr);
  // |y| >= 1 at the solution (some row is violated by s at y = 0), so an absolute 1e-13 on y is
  // a relative 1e-13 on x - a.
  nlopt_set_xtol_abs1(opt.get(), 1e-13);
  nlopt_set_maxeval(opt.get(), max_evaluations);
  double f = 0;
  const nlopt_result code = nlopt_optimize(opt.get(), y->data(), &f);
  *evaluations += nlopt_get_numevals(opt.get());
  return code;
}

// Lawson & Hanson's NNLS: argmin_{y >= 0} ||A y - b|| for a small dense A (n x k).
Eigen::VectorXd Nnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  const Eigen::Index k = A.cols();
  Eigen::VectorXd y = Eigen::VectorXd::Zero(k);
  std::vector<bool> passive(static_cast<std::size_t>(k), false);
  const double tol = 1e-14 * (1 + b.norm()) * (1 + A.norm());
  for (int outer = 0; outer < 3 * k + 3; ++outer) {
    const Eigen::VectorXd w = A.transpose() * (b - A * y);
    Eigen::Index enter = -1;
    double best = tol;
    for (Eigen::Index i = 0; i < k; ++i)
      if (!passive[i] && w(i) > best) best = w(i), enter = i;
    if (enter < 0) break;
    passive[enter] = true;
    for (int inner = 0; inner < 3 * k + 3; ++inner) {
      // Unconstrained least squares on the passive columns.
      std::vector<Eigen::Index> cols;
      for (Eigen::Index i = 0; i < k; ++i)
        if (passive[i]) cols.push_back(i);
      Eigen::MatrixXd ap(A.rows(), static_cast<Eigen::Index>(cols.size()));
      for (std::size_t c = 0; c < cols.size(); ++c) ap.col(c) = A.col(cols[c]);
      const Eigen::VectorXd sp = ap.completeOrthogonalDecomposition().solve(b);
      Eigen::VectorXd s = Eigen::VectorXd::Zero(k);
      for (std::size_t c = 0; c < cols.size(); ++c) s(cols[c]) = sp(c);
      bool positive = true;
      for (Eigen::Index i : cols) positive = positive && s(i) > 0;
      if (positive) {
        y = s;
        break;
      }
      // Move towards s until a passive coordinate reaches zero; it becomes active.
      double alpha = 1;
      for (Eigen::Index i : cols)
        if (s(i) <= 0) alpha = std::min(alpha, y(i) / (y(i) - s(i)));
      y += alpha * (s - y);
      for (Eigen::Index i : cols)
        if (y(i) <= tol) passive[i] = false, y(i) = 0;
    }
  }
  return y;
}

// Multipliers for the candidate out->action: NNLS over the rows with slack <= active_tol.
void RecoverMultipliers(const Rows& rows, core::ConstVectorRef<double> a, double active_tol,
                        ProjectionResult* out) {
  ClearMultipliers(rows, out);
  const Eigen::VectorXd x = out->action;
  std::vector<int> near;
  for (int k = 0; k < rows.count; ++k)
    if (rows.d(k) - rows.c.row(k).head(rows.n).dot(x) <= active_tol) near.push_back(k);
  if (near.empty()) return;
  Eigen::MatrixXd A(rows.n, static_cast<Eigen::Index>(near.size()));
  for (std::size_t c = 0; c < near.size(); ++c)
    A.col(c) = rows.c.row(near[c]).head(rows.n).transpose();
  const Eigen::VectorXd y = Nnls(A, a - x);
  for (std::size_t c = 0; c < near.size(); ++c) SetRowMultiplier(rows, near[c], y(c), false, out);
}

// The LP margin test: max t s.t. c_k^T x + t <= d_k, t <= 1, with x = x+ - x-, t = t+ - t-.
// Returns t* and the LP's x, or an error if the simplex fails.
core::Result<double> LargestMargin(const Rows& rows, std::vector<double>* x) {
  const int n = rows.n, vars = 2 * n + 2;
  core::LinearProgram lp;
  lp.c = Eigen::VectorXd::Zero(vars);
  lp.c(2 * n) = 1;
  lp.c(2 * n + 1) = -1;
  lp.a_eq.resize(0, vars);
  lp.b_eq.resize(0);
  lp.a_ub = Eigen::MatrixXd::Zero(rows.count + 1, vars);
  lp.b_ub = Eigen::VectorXd::Zero(rows.count + 1);
  for (int k = 0; k < rows.count; ++k) {
    lp.a_ub.row(k).head(n) = rows.c.row(k).head(n);
    lp.a_ub.row(k).segment(n, n) = -rows.c.row(k).head(n);
    lp.a_ub(k, 2 * n) = 1;
    lp.a_ub(k, 2 * n + 1) = -1;
    lp.b_ub(k) = rows.d(k);
  }
  lp.a_ub(rows.count, 2 * n) = 1;
  lp.a_ub(rows.count, 2 * n + 1) = -1;
  lp.b_ub(rows.count) = 1;
  const core::Result<core::LpSolution> sol = core::SolveLp(lp);
  if (!sol.ok()) return sol.status();
  const Eigen::VectorXd& v = sol.value().x;
  for (int i = 0; i < n; ++i) (*x)[i] = v(i) - v(n + i);
  return v(2 * n) - v(2 * n + 1);
}

}  // namespace

core::Status SolveNlopt(const ProjectionProblem& problem, const Rows& rows,
                        core::ConstVectorRef<double> a, const ProjectorOptions& options,
                        ProjectionResult* out) {
  const int n = rows.n;
  const double scale = 1 + a.lpNorm<Eigen::Infinity>();
  // Scale s and the shifted right-hand sides (d_k - c_k^T a) / s of the rows of G.
  const double s = MaxViolation(rows, a);
  if (!(s > 0)) return core::NumericalError("nlopt projection: called with a safe action");
  std::vector<double> rhs(static_cast<std::size_t>(rows.g_count));
  for (int k = 0; k < rows.g_count; ++k) rhs[k] = (rows.d(k) - rows.c.row(k).head(n).dot(a)) / s;
  // Bounds on y (NLopt takes +-HUGE_VAL for "none"); the start point clip(0, lb, ub).
  std::vector<double> lb(n, -HUGE_VAL), ub(n, HUGE_VAL), y(n);
  for (int i = 0; i < n; ++i) {
    if (problem.lb.size() == n && problem.lb(i) != -kInf) lb[i] = (problem.lb(i) - a(i)) / s;
    if (problem.ub.size() == n && problem.ub(i) != kInf) ub[i] = (problem.ub(i) - a(i)) / s;
    y[i] = std::clamp(0.0, lb[i], ub[i]);
  }
  // Runs SLSQP from y and checks its answer, whatever the result code says.
  auto attempt = [&](nlopt_result* code) {
    *code = RunSlsqp(rows, rhs, lb, ub, options.max_iterations, &y, &out->iterations);
    out->action = a + s * Eigen::Map<const Eigen::VectorXd>(y.data(), n);
    RecoverMultipliers(rows, a, options.kkt_tolerance * scale, out);
    return CheckProjection(problem, a, options, out);
  };
  nlopt_result code = NLOPT_SUCCESS;
  core::Status check = attempt(&code);
  if (check.ok()) return check;
  // Is the set empty? Decide independently of SLSQP.
  std::vector<double> x(n);
  const core::Result<double> margin = LargestMargin(rows, &x);
  if (!margin.ok())
    return core::NumericalError("nlopt projection: SLSQP failed and so did the LP test: " +
                                margin.status().message());
  if (margin.value() < -options.feasibility_tolerance * scale)
    return core::Infeasible("nlopt projection: the constraints have no common point (LP margin " +
                            std::to_string(margin.value()) + ")");
  // Not empty: restart from the LP's point (clipped into the bounds).
  for (int i = 0; i < n; ++i) y[i] = std::clamp((x[i] - a(i)) / s, lb[i], ub[i]);
  const nlopt_result first = code;
  check = attempt(&code);
  if (check.ok()) return check;
  return core::NumericalError("nlopt projection: SLSQP failed (result codes " +
                              std::to_string(first) + ", " + std::to_string(code) +
                              "): " + check.message());
}

}  // namespace tailsafe::shields::internal
