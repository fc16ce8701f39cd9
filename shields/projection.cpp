#include "shields/projection.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "shields/projection_internal.h"

namespace tailsafe::shields {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A row of G whose norm is at most this fraction of the largest row norm is a zero row.
constexpr double kZeroRowRelative = 1e-12;

double LargestRowNorm(const Eigen::MatrixXd& g) {
  double largest = 0;
  for (Eigen::Index i = 0; i < g.rows(); ++i) largest = std::max(largest, g.row(i).norm());
  return largest;
}

bool IsZeroRow(double norm, double largest) { return norm <= kZeroRowRelative * largest; }

}  // namespace

const char* ProjectionBackendName(ProjectionBackend backend) {
  switch (backend) {
    case ProjectionBackend::kExact:
      return "exact";
    case ProjectionBackend::kNlopt:
      return "nlopt";
    case ProjectionBackend::kCeres:
      return "ceres";
  }
  return "unknown";
}

core::Status ProjectorOptions::Validate() const {
  if (max_dim < 1) return core::InvalidArgument("projection.max_dim must be >= 1");
  if (max_constraints < 0) return core::InvalidArgument("projection.max_constraints must be >= 0");
  if (!(feasibility_tolerance > 0))
    return core::InvalidArgument("projection.feasibility_tolerance must be positive");
  if (!(kkt_tolerance > 0))
    return core::InvalidArgument("projection.kkt_tolerance must be positive");
  if (max_iterations < 1) return core::InvalidArgument("projection.max_iterations must be >= 1");
  return core::Status::Ok();
}

void ProjectionResult::Resize(int n, int m) {
  action.resize(n);
  mu.resize(m);
  nu_upper.resize(n);
  nu_lower.resize(n);
  active_set.reserve(static_cast<std::size_t>(m + 2 * n));
}

core::Status CheckProjection(const ProjectionProblem& problem, core::ConstVectorRef<double> a,
                             const ProjectorOptions& options, ProjectionResult* result) {
  const Eigen::Index n = a.size(), m = problem.g.rows();
  const Eigen::VectorXd& x = result->action;
  if (x.size() != n || result->mu.size() != m || result->nu_upper.size() != n ||
      result->nu_lower.size() != n)
    return core::InvalidArgument("CheckProjection: result sizes do not match the problem");
  if (!x.allFinite() || !result->mu.allFinite() || !result->nu_upper.allFinite() ||
      !result->nu_lower.allFinite())
    return core::NumericalError("projection candidate is not finite");
  const bool has_lb = problem.lb.size() == n, has_ub = problem.ub.size() == n;
  const double largest = LargestRowNorm(problem.g);
  double violation = 0, kkt = 0;
  // Rows of G: violation, dual feasibility and complementarity in distance units.
  for (Eigen::Index i = 0; i < m; ++i) {
    const double norm = problem.g.row(i).norm();
    const double mu = result->mu(i);
    if (IsZeroRow(norm, largest) || problem.h(i) == kInf) {
      // 0 <= h_i (or no constraint): it cannot carry a multiplier.
      if (problem.h(i) < 0) violation = kInf;
      kkt = std::max(kkt, std::abs(mu));
      continue;
    }
    const double slack = (problem.h(i) - problem.g.row(i).dot(x)) / norm;
    const double mu_hat = mu * norm;
    violation = std::max(violation, -slack);
    kkt = std::max({kkt, -mu_hat, std::min(std::abs(mu_hat), std::abs(slack))});
  }
  // Box rows.
  for (Eigen::Index j = 0; j < n; ++j) {
    const double ub = has_ub ? problem.ub(j) : kInf, lb = has_lb ? problem.lb(j) : -kInf;
    const double nu_u = result->nu_upper(j), nu_l = result->nu_lower(j);
    violation = std::max({violation, x(j) - ub, lb - x(j)});
    kkt = std::max({kkt, -nu_u, -nu_l, std::min(std::abs(nu_u), std::abs(ub - x(j))),
                    std::min(std::abs(nu_l), std::abs(x(j) - lb))});
  }
  // Stationarity: a' - a + G^T mu + nu_upper - nu_lower = 0.
  for (Eigen::Index j = 0; j < n; ++j) {
    double s = x(j) - a(j) + result->nu_upper(j) - result->nu_lower(j);
    for (Eigen::Index i = 0; i < m; ++i) s += problem.g(i, j) * result->mu(i);
    kkt = std::max(kkt, std::abs(s));
  }
  result->max_violation = violation;
  result->kkt_residual = kkt;
  result->distance = (x - a).norm();
  const double scale = 1 + a.lpNorm<Eigen::Infinity>();
  if (!(violation <= options.feasibility_tolerance * scale))
    return core::NumericalError("projection candidate violates a constraint by " +
                                std::to_string(violation));
  if (!(kkt <= options.kkt_tolerance * scale))
    return core::NumericalError("projection candidate has KKT residual " + std::to_string(kkt));
  return core::Status::Ok();
}

namespace internal {

void Rows::Reserve(int max_dim, int max_constraints) {
  const int capacity = max_constraints + 2 * max_dim;
  c.setZero(capacity, max_dim);
  d.setZero(capacity);
  norm.setOnes(capacity);
  origin.setZero(capacity);
}

core::Status BuildRows(const ProjectionProblem& problem, core::ConstVectorRef<double> a,
                       Rows* rows) {
  const int n = static_cast<int>(a.size()), m = static_cast<int>(problem.g.rows());
  // Shapes and capacity.
  if (n < 1) return core::InvalidArgument("projection: the action is empty");
  if (n > rows->c.cols())
    return core::InvalidArgument("projection: action dimension " + std::to_string(n) +
                                 " exceeds projection.max_dim " + std::to_string(rows->c.cols()));
  if (m > 0 && problem.g.cols() != n)
    return core::InvalidArgument("projection: G has " + std::to_string(problem.g.cols()) +
                                 " columns for an action of dimension " + std::to_string(n));
  if (problem.h.size() != m)
    return core::InvalidArgument("projection: h has " + std::to_string(problem.h.size()) +
                                 " entries for " + std::to_string(m) + " rows of G");
  if (m > rows->c.rows() - 2 * rows->c.cols())
    return core::InvalidArgument("projection: " + std::to_string(m) +
                                 " rows of G exceed projection.max_constraints");
  const bool has_lb = problem.lb.size() == n, has_ub = problem.ub.size() == n;
  if ((!has_lb && problem.lb.size() != 0) || (!has_ub && problem.ub.size() != 0))
    return core::InvalidArgument("projection: lb and ub must be empty or of the action's size");
  // Values: NaN is malformed; infinities have the meanings documented in the header.
  if (!a.allFinite()) return core::InvalidArgument("projection: the action is not finite");
  if (!problem.g.allFinite()) return core::InvalidArgument("projection: G is not finite");
  if (problem.h.hasNaN() || (has_lb && problem.lb.hasNaN()) || (has_ub && problem.ub.hasNaN()))
    return core::InvalidArgument("projection: h, lb or ub contains NaN");
  rows->n = n;
  rows->m = m;
  int k = 0;
  // Rows of G, normalised.
  const double largest = LargestRowNorm(problem.g);
  for (int i = 0; i < m; ++i) {
    const double norm = problem.g.row(i).norm(), h = problem.h(i);
    if (h == kInf) continue;
    if (h == -kInf) return core::Infeasible("projection: h_" + std::to_string(i) + " = -inf");
    if (IsZeroRow(norm, largest)) {
      if (h < 0)
        return core::Infeasible("projection: row " + std::to_string(i) +
                                " of G is zero and h_i < 0");
      continue;
    }
    rows->c.row(k).head(n) = problem.g.row(i) / norm;
    rows->d(k) = h / norm;
    rows->norm(k) = norm;
    rows->origin(k) = i;
    ++k;
  }
  rows->g_count = k;
  // Box rows: upper bounds, then lower bounds.
  for (int j = 0; j < n; ++j) {
    const double lb = has_lb ? problem.lb(j) : -kInf, ub = has_ub ? problem.ub(j) : kInf;
    if (lb > ub || lb == kInf || ub == -kInf)
      return core::Infeasible("projection: empty box in coordinate " + std::to_string(j));
  }
  for (int side = 0; side < 2; ++side) {
    for (int j = 0; j < n; ++j) {
      const double bound =
          side == 0 ? (has_ub ? problem.ub(j) : kInf) : (has_lb ? -problem.lb(j) : kInf);
      if (bound == kInf) continue;
      rows->c.row(k).head(n).setZero();
      rows->c(k, j) = side == 0 ? 1.0 : -1.0;
      rows->d(k) = bound;
      rows->norm(k) = 1.0;
      rows->origin(k) = m + side * n + j;
      ++k;
    }
  }
  rows->count = k;
  return core::Status::Ok();
}

double MaxViolation(const Rows& rows, core::ConstVectorRef<double> x) {
  double worst = -kInf;
  for (int k = 0; k < rows.count; ++k)
    worst = std::max(worst, rows.c.row(k).head(rows.n).dot(x) - rows.d(k));
  return worst;
}

void ClearMultipliers(const Rows& rows, ProjectionResult* out) {
  (void)rows;
  out->mu.setZero();
  out->nu_upper.setZero();
  out->nu_lower.setZero();
  out->active_set.clear();
}

void SetRowMultiplier(const Rows& rows, int k, double y, bool force_active, ProjectionResult* out) {
  const int origin = rows.origin(k), m = rows.m, n = rows.n;
  const double value = y / rows.norm(k);
  if (origin < m) {
    out->mu(origin) = value;
  } else if (origin < m + n) {
    out->nu_upper(origin - m) = value;
  } else {
    out->nu_lower(origin - m - n) = value;
  }
  if (y > 0 || force_active) out->active_set.push_back(origin);
}

}  // namespace internal

struct Projector::Workspace {
  internal::Rows rows;
  internal::ExactWorkspace exact;
};

Projector::Projector(const ProjectorOptions& options)
    : options_(options), ws_(std::make_unique<Workspace>()) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  ws_->rows.Reserve(options.max_dim, options.max_constraints);
  ws_->exact.Reserve(options.max_dim, options.max_constraints);
}

Projector::~Projector() = default;
Projector::Projector(Projector&&) noexcept = default;
Projector& Projector::operator=(Projector&&) noexcept = default;

core::Status Projector::Project(const ProjectionProblem& problem, core::ConstVectorRef<double> a,
                                ProjectionResult* out) {
  internal::Rows& rows = ws_->rows;
  if (core::Status s = internal::BuildRows(problem, a, &rows); !s.ok()) return s;
  out->Resize(rows.n, rows.m);
  internal::ClearMultipliers(rows, out);
  out->iterations = 0;
  // A safe action passes through unchanged (no tolerance: "safe" means every row holds).
  if (!(internal::MaxViolation(rows, a) > 0)) {
    out->action = a;
    out->intervened = false;
    return CheckProjection(problem, a, options_, out);
  }
  core::Status s;
  switch (options_.backend) {
    case ProjectionBackend::kExact:
      s = internal::SolveExact(rows, a, options_, &ws_->exact, out);
      break;
    case ProjectionBackend::kNlopt:
      s = internal::SolveNlopt(problem, rows, a, options_, out);
      break;
    case ProjectionBackend::kCeres:
      s = internal::SolveCeres(problem, rows, a, options_, out);
      break;
  }
  if (!s.ok()) return s;
  std::sort(out->active_set.begin(), out->active_set.end());
  out->intervened = true;
  return CheckProjection(problem, a, options_, out);
}

core::Result<ProjectionResult> Projector::Project(const ProjectionProblem& problem,
                                                  core::ConstVectorRef<double> a) {
  ProjectionResult result;
  if (core::Status s = Project(problem, a, &result); !s.ok()) return s;
  return result;
}

}  // namespace tailsafe::shields
