#include "core/lp.h"

#include <cmath>
#include <vector>

namespace tailsafe::core {
namespace {

// Tableau rows 0..m-1 are constraints, row m the objective (reduced costs of a minimisation);
// the last column is the right-hand side.
struct Tableau {
  Matrix<double> t;
  std::vector<int> basis;  // basic variable of each constraint row
  int pivots = 0;

  int rows() const { return static_cast<int>(t.rows()) - 1; }
  int cols() const { return static_cast<int>(t.cols()) - 1; }

  void Pivot(int r, int col) {
    t.row(r) /= t(r, col);
    for (int i = 0; i <= rows(); ++i)
      if (i != r && t(i, col) != 0) t.row(i) -= t(i, col) * t.row(r);
    basis[r] = col;
    ++pivots;
  }

  // Minimises the objective row over the columns allowed[j]; false if unbounded.
  bool Run(const std::vector<bool>& allowed, double tol) {
    for (int iter = 0; iter < 100000; ++iter) {
      // Bland: the lowest-index column with a negative reduced cost enters.
      int enter = -1;
      for (int j = 0; j < cols(); ++j)
        if (allowed[j] && t(rows(), j) < -tol) {
          enter = j;
          break;
        }
      if (enter < 0) return true;
      // Ratio test; ties broken by the lowest basic variable index (Bland).
      int leave = -1;
      double best = 0;
      for (int i = 0; i < rows(); ++i) {
        if (t(i, enter) <= tol) continue;
        const double ratio = t(i, cols()) / t(i, enter);
        if (leave < 0 || ratio < best - tol ||
            (std::abs(ratio - best) <= tol && basis[i] < basis[leave])) {
          leave = i;
          best = ratio;
        }
      }
      if (leave < 0) return false;
      Pivot(leave, enter);
    }
    TS_CHECK(false) << "simplex did not terminate (Bland's rule prevents cycling)";
    return false;
  }
};

}  // namespace

Result<LpSolution> SolveLp(const LinearProgram& lp, double tol) {
  const int n = static_cast<int>(lp.c.size());
  const int m_eq = static_cast<int>(lp.a_eq.rows()), m_ub = static_cast<int>(lp.a_ub.rows());
  if ((m_eq > 0 && lp.a_eq.cols() != n) || (m_ub > 0 && lp.a_ub.cols() != n) ||
      lp.b_eq.size() != m_eq || lp.b_ub.size() != m_ub)
    return InvalidArgument("SolveLp: inconsistent shapes");
  if (!lp.c.allFinite() || !lp.a_eq.allFinite() || !lp.a_ub.allFinite() || !lp.b_eq.allFinite() ||
      !lp.b_ub.allFinite())
    return InvalidArgument("SolveLp: non-finite data");
  // Columns: x (n), slacks (m_ub), artificials (m); rows: equalities then inequalities.
  const int m = m_eq + m_ub, cols = n + m_ub + m;
  Tableau tab;
  tab.t = Matrix<double>::Zero(m + 1, cols + 1);
  tab.basis.assign(m, 0);
  for (int i = 0; i < m; ++i) {
    const bool eq = i < m_eq;
    const int k = eq ? i : i - m_eq;
    Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(cols + 1);
    row.head(n) = eq ? lp.a_eq.row(k) : lp.a_ub.row(k);
    if (!eq) row(n + k) = 1.0;
    row(cols) = eq ? lp.b_eq(k) : lp.b_ub(k);
    if (row(cols) < 0) row = -row;  // keep the right-hand side non-negative
    row(n + m_ub + i) = 1.0;        // artificial
    tab.t.row(i) = row;
    tab.basis[i] = n + m_ub + i;
  }
  // Phase 1: minimise the sum of the artificials.
  for (int i = 0; i < m; ++i) tab.t.row(m) -= tab.t.row(i);
  for (int i = 0; i < m; ++i) tab.t(m, n + m_ub + i) = 0;
  std::vector<bool> all(cols, true);
  tab.Run(all, tol);
  if (-tab.t(m, cols) > 1e-8 * (1 + lp.b_eq.cwiseAbs().sum() + lp.b_ub.cwiseAbs().sum()))
    return NumericalError("SolveLp: infeasible (phase-1 residual " +
                          std::to_string(-tab.t(m, cols)) + ")");
  // Drive artificials out of the basis where possible (degenerate rows).
  for (int i = 0; i < m; ++i) {
    if (tab.basis[i] < n + m_ub) continue;
    for (int j = 0; j < n + m_ub; ++j)
      if (std::abs(tab.t(i, j)) > tol) {
        tab.Pivot(i, j);
        break;
      }
  }
  // Phase 2: minimise -c^T x over the original and slack columns.
  tab.t.row(m).setZero();
  tab.t.row(m).head(n) = -lp.c.transpose();
  for (int i = 0; i < m; ++i) {
    const int b = tab.basis[i];
    if (tab.t(m, b) != 0) tab.t.row(m) -= tab.t(m, b) * tab.t.row(i);
  }
  std::vector<bool> allowed(cols, true);
  for (int j = n + m_ub; j < cols; ++j) allowed[j] = false;
  if (!tab.Run(allowed, tol)) return NumericalError("SolveLp: unbounded");
  LpSolution sol;
  sol.x = Vector<double>::Zero(n);
  for (int i = 0; i < m; ++i)
    if (tab.basis[i] < n) sol.x(tab.basis[i]) = tab.t(i, cols);
  sol.objective = lp.c.dot(sol.x);
  sol.pivots = tab.pivots;
  return sol;
}

}  // namespace tailsafe::core
