#include "algos/dual_qp.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <boost/math/tools/minima.hpp>
#include <cmath>
#include <limits>
#include <nlopt.hpp>

#include "algos/cpo.h"
#include "core/nnls.h"

namespace tailsafe::algos {

using core::Matrix;
using core::Vector;

std::vector<std::pair<const char*, DualBackend>> OptionChoices(DualBackend) {
  return {{"nlopt", DualBackend::kNlopt}, {"ceres", DualBackend::kCeres}};
}

namespace {

struct QpData {
  const Matrix<double>* S;
  const Vector<double>* b;
};

// 1/2 nu^T S nu - b^T nu and its gradient S nu - b. No exceptions cross this callback.
double QpObjective(unsigned n, const double* x, double* grad, void* data) {
  const auto* d = static_cast<const QpData*>(data);
  const Eigen::Map<const Vector<double>> nu(x, n);
  const Vector<double> s_nu = (*d->S) * nu;
  if (grad) Eigen::Map<Vector<double>>(grad, n) = s_nu - *d->b;
  return 0.5 * nu.dot(s_nu) - d->b->dot(nu);
}

core::Result<Vector<double>> QpNlopt(const Matrix<double>& S, const Vector<double>& b) {
  const auto k = static_cast<unsigned>(b.size());
  QpData data{&S, &b};
  nlopt::opt opt(nlopt::LD_MMA, k);
  opt.set_lower_bounds(std::vector<double>(k, 0.0));
  opt.set_upper_bounds(std::vector<double>(k, 1e9));
  opt.set_min_objective(QpObjective, &data);
  opt.set_xtol_rel(1e-13);
  opt.set_ftol_abs(1e-16);
  opt.set_maxeval(10000);
  std::vector<double> x(k, 0.0);
  double f = 0;
  try {
    opt.optimize(x, f);
  } catch (const nlopt::roundoff_limited&) {
    // x holds the last iterate, at rounding level of the optimum.
  } catch (const std::exception& e) {
    return core::NumericalError(std::string("dual QP (NLopt) failed: ") + e.what());
  }
  return Vector<double>(Eigen::Map<const Vector<double>>(x.data(), k));
}

core::Result<Vector<double>> QpCeres(const Matrix<double>& S, const Vector<double>& b) {
  const Eigen::SelfAdjointEigenSolver<Matrix<double>> eig(S);
  if (eig.info() != Eigen::Success) return core::NumericalError("dual QP: S has no eigenbasis");
  const double floor = 1e-12 * std::max(1.0, eig.eigenvalues().maxCoeff());
  const Vector<double> root = eig.eigenvalues().cwiseMax(floor).cwiseSqrt();
  // M = Lambda^1/2 U^T, y = M^-T b = Lambda^-1/2 U^T b.
  const Eigen::MatrixXd m = root.asDiagonal() * eig.eigenvectors().transpose();
  const Eigen::VectorXd y = (eig.eigenvectors().transpose() * b).cwiseQuotient(root);
  const auto nnls = core::SolveNnlsCeres(m, y);
  if (!nnls.ok()) return core::NumericalError("dual QP (Ceres): " + nnls.status().message());
  return Vector<double>(nnls.value().u);
}

double CpoDualValue(double q, const Vector<double>& r, const Matrix<double>& S,
                    const Vector<double>& c, double delta, double lambda,
                    const Vector<double>& nu) {
  const double quad = q + 2 * nu.dot(r) + nu.dot(S * nu);
  return -quad / (2 * lambda) + nu.dot(c) - lambda * delta / 2;
}

}  // namespace

core::Result<Vector<double>> SolveNonNegativeQp(const Matrix<double>& S, const Vector<double>& b,
                                                DualBackend backend) {
  if (S.rows() != b.size() || S.cols() != b.size() || b.size() < 1)
    return core::InvalidArgument("dual QP: S must be K x K and b of size K >= 1");
  if (!S.allFinite() || !b.allFinite()) return core::InvalidArgument("dual QP: non-finite input");
  return backend == DualBackend::kNlopt ? QpNlopt(S, b) : QpCeres(S, b);
}

core::Result<CpoMultiDual> SolveCpoDualMulti(double q, const Vector<double>& r,
                                             const Matrix<double>& S, const Vector<double>& c,
                                             double delta, DualBackend backend) {
  if (backend == DualBackend::kNlopt) return SolveCpoDualNlopt(q, r, S, c, delta);
  const int k = static_cast<int>(r.size());
  if (S.rows() != k || S.cols() != k || c.size() != k || k < 1)
    return core::InvalidArgument("SolveCpoDualMulti: inconsistent sizes");
  CpoMultiDual out;
  out.nu = Vector<double>::Zero(k);
  // The same per-constraint infeasibility test as SolveCpoDualNlopt.
  for (int i = 0; i < k; ++i)
    if (c(i) > 0 && S(i, i) > 0 && c(i) * c(i) / S(i, i) > delta) {
      out.feasible = false;
      return out;
    }
  core::Status failure = core::Status::Ok();
  Vector<double> nu = out.nu;
  // phi(lambda) with its maximiser nu*(lambda) (negated: Brent minimises).
  auto neg_phi = [&](double log_lambda) {
    const double lambda = std::exp(log_lambda);
    const auto inner = SolveNonNegativeQp(S, lambda * c - r, DualBackend::kCeres);
    if (!inner.ok()) {
      failure = inner.status();
      return std::numeric_limits<double>::infinity();
    }
    nu = inner.value();
    return -CpoDualValue(q, r, S, c, delta, lambda, nu);
  };
  std::uintmax_t iterations = 200;
  const auto best = boost::math::tools::brent_find_minima(
      neg_phi, std::log(1e-8), std::log(1e6), std::numeric_limits<double>::digits / 2, iterations);
  if (!failure.ok()) return failure;
  out.lambda = std::exp(best.first);
  neg_phi(best.first);  // nu at the returned lambda
  out.nu = nu;
  out.dual_value = -best.second;
  return out;
}

}  // namespace tailsafe::algos
