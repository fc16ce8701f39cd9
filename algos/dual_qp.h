// The small dual subproblems of the constrained learners with several cost channels, with two
// selectable back ends that agree on the same inputs (tests/unit/algos/dual_qp_test.cpp):
//   nlopt  bounded gradient-based (MMA, Svanberg 2002) on the dual itself;
//   ceres  as non-negative least squares (Lawson & Hanson's NNLS, core/nnls.h, its
//          subproblems solved by Ceres).
//
// The bound-constrained quadratic min_{nu >= 0} 1/2 nu^T S nu - b^T nu (S symmetric positive
// semi-definite, K x K) is, with S = M^T M (M = Lambda^1/2 U^T from S = U Lambda U^T) and
// M^T y = b, the NNLS min_{nu >= 0} ||M nu - y||^2 / 2 up to a constant. Eigenvalues below
// 1e-12 max(Lambda, 1) are raised to that floor, a ridge that keeps y defined when S is singular
// (and changes nu by at most the floor's relative size where the quadratic is strictly convex).
//
// CPO's K-constraint dual (Achiam et al. 2017, eq. 10, algos/cpo.h),
//   max_{lambda > 0, nu >= 0} D(lambda, nu) = -(q + 2 nu^T r + nu^T S nu) / (2 lambda)
//                                            + nu^T c - lambda delta / 2,
// is jointly concave (the quadratic-over-linear term is jointly convex because q >= r^T S^-1 r,
// Cauchy-Schwarz in the H^-1 inner product). nlopt maximises it jointly (SolveCpoDualNlopt);
// ceres maximises phi(lambda) = max_{nu >= 0} D(lambda, nu), concave, by Brent's method on
// log lambda in [1e-8, 1e6] (Brent 1973, boost::math::tools::brent_find_minima), whose inner
// maximum is the quadratic above with b = lambda c - r.
#ifndef TAILSAFE_ALGOS_DUAL_QP_H_
#define TAILSAFE_ALGOS_DUAL_QP_H_

#include <utility>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace tailsafe::algos {

struct CpoMultiDual;  // algos/cpo.h

enum class DualBackend { kNlopt, kCeres };
std::vector<std::pair<const char*, DualBackend>> OptionChoices(DualBackend);

// argmin_{nu >= 0} 1/2 nu^T S nu - b^T nu.
core::Result<core::Vector<double>> SolveNonNegativeQp(const core::Matrix<double>& S,
                                                      const core::Vector<double>& b,
                                                      DualBackend backend);

// CPO's K-constraint dual by the chosen back end (nlopt: SolveCpoDualNlopt).
core::Result<CpoMultiDual> SolveCpoDualMulti(double q, const core::Vector<double>& r,
                                             const core::Matrix<double>& S,
                                             const core::Vector<double>& c, double delta,
                                             DualBackend backend);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_DUAL_QP_H_
