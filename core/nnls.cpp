#include "core/nnls.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <vector>

namespace tailsafe::core {
namespace {

// r(u) = M u - e, a linear residual with the constant Jacobian M.
class NnlsResidual final : public ceres::CostFunction {
 public:
  NnlsResidual(const Eigen::MatrixXd& m, const Eigen::VectorXd& e) : m_(m), e_(e) {
    set_num_residuals(static_cast<int>(m.rows()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(m.cols()));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Index rows = m_.rows(), cols = m_.cols();
    const Eigen::Map<const Eigen::VectorXd> u(parameters[0], cols);
    Eigen::Map<Eigen::VectorXd> r(residuals, rows);
    r.noalias() = m_ * u;  // no temporary (a product assigned alone)
    r -= e_;
    if (jacobians != nullptr && jacobians[0] != nullptr)
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          jacobians[0], rows, cols) = m_;
    return true;
  }

 private:
  const Eigen::MatrixXd& m_;
  const Eigen::VectorXd& e_;
};

// Lawson & Hanson's least-squares subproblem on the passive columns, solved by Ceres:
// v = argmin ||M_P v - e||. The problem is linear, so one Levenberg-Marquardt step with the
// largest trust region (damping 1e-16 relative: a Gauss-Newton step by dense QR) solves it and a
// second one removes rounding; more iterations only produce "invalid steps" at the optimum
// (zero gradient), after which Ceres reports the solution unusable. Measured on 2000 random
// (n+1) x k subproblems: relative error <= 1.3e-12 (one step: 1.5e-9; trust radius 1e12: 1e-8).
bool SolvePassiveLeastSquares(const Eigen::MatrixXd& mp, const Eigen::VectorXd& e,
                              Eigen::VectorXd* v, int* iterations) {
  v->setZero(mp.cols());
  NnlsResidual residual(mp, e);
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

Result<NnlsResult> SolveNnlsCeres(const Eigen::MatrixXd& m, const Eigen::VectorXd& e) {
  if (e.size() != m.rows()) return InvalidArgument("NNLS: e has the wrong size");
  const int K = static_cast<int>(m.cols());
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
      mp.resize(m.rows(), static_cast<Eigen::Index>(passive.size()));
      for (std::size_t c = 0; c < passive.size(); ++c) mp.col(c) = m.col(passive[c]);
      if (!SolvePassiveLeastSquares(mp, e, &v, &iterations))
        return NumericalError("NNLS: a least-squares subproblem failed (Ceres)");
      if (inner > 3 * K + 3) return NumericalError("NNLS did not converge");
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
  NnlsResult out;
  out.u = std::move(u);
  out.iterations = iterations;
  return out;
}

}  // namespace tailsafe::core
