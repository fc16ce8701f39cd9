// Non-negative least squares, u* = argmin_{u >= 0} ||M u - e||, by Lawson & Hanson's active-set
// Algorithm NNLS (C. L. Lawson, R. J. Hanson, "Solving Least Squares Problems", 1974, ch. 23,
// section 3), each unconstrained least-squares subproblem on the passive set solved by Ceres.
// The shields' Ceres projection (through least-distance programming) and the Ceres back end of
// the dual subproblems (algos/dual_qp.h) stand on it. Ceres' headers stay in nnls.cpp.
//
// Why not Ceres' own bounds: posed directly (one residual block M u - e, u >= 0 by
// SetParameterLowerBound), Ceres 2.1's projected Levenberg-Marquardt/dogleg steps stall on
// underdetermined problems (measured in shields/projection_ceres.cpp), so the non-negativity is
// kept by the active-set logic.
#ifndef TAILSAFE_CORE_NNLS_H_
#define TAILSAFE_CORE_NNLS_H_

#include <Eigen/Core>

#include "core/status.h"

namespace tailsafe::core {

struct NnlsResult {
  Eigen::VectorXd u;
  int iterations = 0;  // Ceres iterations over all subproblems
};

// Terminates in finitely many steps (capped at 3K + 3 rounds of the outer loop); an error names
// a failed subproblem or a loop that did not converge.
Result<NnlsResult> SolveNnlsCeres(const Eigen::MatrixXd& m, const Eigen::VectorXd& e);

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_NNLS_H_
