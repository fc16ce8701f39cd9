#include "shields/safety_layer.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace tailsafe::shields {

double SafetyLayerMultiplier(core::ConstVectorRef<double> mu, core::ConstVectorRef<double> g,
                             double c, double limit) {
  const double gg = g.squaredNorm();
  TS_CHECK(gg > 0) << "SafetyLayerMultiplier needs a non-zero constraint gradient";
  return std::max(0.0, (g.dot(mu) + c - limit) / gg);
}

core::Result<SafetyLayerResult> SafetyLayerOne(core::ConstVectorRef<double> mu,
                                               core::ConstVectorRef<double> g, double c,
                                               double limit) {
  if (mu.size() != g.size() || mu.size() == 0)
    return core::InvalidArgument("safety layer: mu and g must have the same, non-zero size");
  if (!mu.allFinite() || !g.allFinite() || !std::isfinite(c) || !std::isfinite(limit))
    return core::InvalidArgument("safety layer: non-finite input");
  SafetyLayerResult out;
  out.action = mu;
  out.lambda = Eigen::VectorXd::Zero(1);
  if (g.squaredNorm() == 0) {
    // The cost does not depend on the action: either always or never satisfied.
    if (c > limit) return core::Infeasible("safety layer: c > C and the cost ignores the action");
    return out;
  }
  // Eq. 6: lambda* = max(0, (g^T mu + c - C) / (g^T g)); eq. 5: a* = mu - lambda* g.
  const double lambda = SafetyLayerMultiplier(mu, g, c, limit);
  out.lambda(0) = lambda;
  out.action = mu - lambda * g;
  out.intervened = lambda > 0;
  return out;
}

core::Result<SafetyLayerResult> SafetyLayer(core::ConstVectorRef<double> mu,
                                            const Eigen::MatrixXd& g,
                                            core::ConstVectorRef<double> c,
                                            core::ConstVectorRef<double> limits,
                                            Projector* projector) {
  const Eigen::Index n = mu.size(), k = g.rows();
  if (n == 0 || (k > 0 && g.cols() != n) || c.size() != k || limits.size() != k)
    return core::InvalidArgument("safety layer: g must be (K x n) with c and limits of size K");
  if (!mu.allFinite() || !g.allFinite() || !c.allFinite() || !limits.allFinite())
    return core::InvalidArgument("safety layer: non-finite input");
  // Largest single multiplier (Dalal et al.'s rule for several constraints). Zero rows with
  // c_i > C_i make the set empty; the projection reports that below.
  SafetyLayerResult out;
  out.action = mu;
  out.lambda = Eigen::VectorXd::Zero(k);
  Eigen::Index best = -1;
  double best_lambda = 0;
  bool empty_row = false;
  for (Eigen::Index i = 0; i < k; ++i) {
    const double gg = g.row(i).squaredNorm();
    if (gg == 0) {
      empty_row = empty_row || c(i) > limits(i);
      continue;
    }
    const double lambda = std::max(0.0, (g.row(i).dot(mu) + c(i) - limits(i)) / gg);
    if (lambda > best_lambda) best_lambda = lambda, best = i;
  }
  if (empty_row)
    return core::Infeasible("safety layer: c_i > C_i for a cost that ignores the action");
  if (best < 0) return out;  // mu is safe
  out.action = mu - best_lambda * g.row(best).transpose();
  out.lambda(best) = best_lambda;
  out.intervened = true;
  // Accept the closed form only if it satisfies every constraint (then it is exact).
  const double tol =
      projector->options().feasibility_tolerance * (1 + mu.lpNorm<Eigen::Infinity>());
  bool feasible = true;
  for (Eigen::Index i = 0; i < k && feasible; ++i) {
    const double norm = g.row(i).norm();
    if (norm > 0) feasible = (g.row(i).dot(out.action) + c(i) - limits(i)) / norm <= tol;
  }
  if (feasible) return out;
  // Several active constraints: the exact projection onto all of them.
  ProjectionProblem problem{g, limits - c, {}, {}};
  ProjectionResult projection;
  if (core::Status s = projector->Project(problem, mu, &projection); !s.ok()) return s;
  out.action = projection.action;
  out.lambda = projection.mu;
  out.projected = true;
  return out;
}

}  // namespace tailsafe::shields
