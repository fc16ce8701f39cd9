// A small dense linear-program solver: the two-phase simplex method with Bland's rule
// (Dantzig 1963; Bland 1977), exact enough for the toy CMDPs whose constrained optima the tests
// compute as linear programs over occupancy measures (Altman 1999, ch. 3).
//
//   maximise c^T x  subject to  A_eq x = b_eq,  A_ub x <= b_ub,  x >= 0.
//
// Dense tableau, O(rows x cols) per pivot: for problems with tens of variables, not for large LPs.
#ifndef TAILSAFE_CORE_LP_H_
#define TAILSAFE_CORE_LP_H_

#include "core/status.h"
#include "core/types.h"

namespace tailsafe::core {

struct LinearProgram {
  Vector<double> c;     // (n)
  Matrix<double> a_eq;  // (m_eq x n), may have 0 rows
  Vector<double> b_eq;  // (m_eq)
  Matrix<double> a_ub;  // (m_ub x n), may have 0 rows
  Vector<double> b_ub;  // (m_ub)
};

struct LpSolution {
  Vector<double> x;
  double objective = 0;
  int pivots = 0;
};

// kNumerical status "infeasible" or "unbounded" when there is no optimum; InvalidArgument for
// inconsistent shapes or non-finite data.
Result<LpSolution> SolveLp(const LinearProgram& lp, double tolerance = 1e-10);

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_LP_H_
