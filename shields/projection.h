// Projection of an action onto a polyhedral safe set, the core subproblem of safety layers and
// shields (Dalal et al. 2018, "Safe exploration in continuous action spaces", eq. 5; Amos & Kolter
// 2017 for the QP-layer view):
//
//   a' = argmin_{x} 1/2 ||x - a||^2   subject to   G x <= h,   lb <= x <= ub.          (P)
//
// (P) is a strictly convex QP, so a' is unique whenever the set is non-empty. Its KKT conditions,
// with multipliers mu (m) for the rows of G and nu_upper, nu_lower (n) for the box, are
//
//   stationarity     a' - a + G^T mu + nu_upper - nu_lower = 0
//   primal           G a' <= h,  lb <= a' <= ub
//   dual             mu, nu_upper, nu_lower >= 0
//   complementarity  mu_i (h_i - g_i^T a') = 0, nu_upper_j (ub_j - a'_j) = 0, nu_lower_j (a'_j -
//   lb_j) = 0
//
// Three interchangeable back ends solve (P):
//   kExact  Goldfarb & Idnani's dual active-set method (Math. Programming 27, 1983) in Eigen, with
//           the QR factors of the active normals updated by Givens rotations (Powell's
//           implementation; QuadProg++ layout). Allocation-free after construction. The default.
//   kNlopt  NLopt's SLSQP (Kraft 1988), gradients analytic, box as bounds, rows of G as one vector
//           inequality constraint. NLopt 2.7.1 can report success at infeasible points and reports
//           an empty set as a generic failure, so emptiness is decided by an LP (core::SolveLp).
//   kCeres  Least-distance programming solved as non-negative least squares (Lawson & Hanson,
//           "Solving Least Squares Problems", 1974, ch. 23): Lawson & Hanson's NNLS active-set
//           algorithm keeps u >= 0 and Ceres solves its least-squares subproblems (Ceres' own
//           bounds stall on this NNLS, see projection_ceres.cpp); an empty set shows as a zero
//           NNLS residual.
//
// Whatever the back end, Projector::Project re-checks every candidate (feasibility and the KKT
// conditions above, CheckProjection) before returning it. An empty safe set is reported with
// StatusCode::kInfeasible and never as an action; a candidate that fails the checks is reported
// with StatusCode::kNumerical. Details of each back end are in its .cpp file.
#ifndef TAILSAFE_SHIELDS_PROJECTION_H_
#define TAILSAFE_SHIELDS_PROJECTION_H_

#include <memory>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace tailsafe::shields {

enum class ProjectionBackend { kExact, kNlopt, kCeres };

// "exact", "nlopt", "ceres".
const char* ProjectionBackendName(ProjectionBackend backend);

// The safe set {x : G x <= h, lb <= x <= ub} of one projection.
//  - G may have zero rows (box only). A zero row (norm <= 1e-12 times the largest row norm) is
//    the constraint 0 <= h_i: ignored when h_i >= 0, an empty set when h_i < 0. h_i = +inf drops
//    row i, h_i = -inf makes the set empty.
//  - lb and ub may be empty (no box) or have entries -inf / +inf; lb_j > ub_j is an empty set.
//  - NaN anywhere, or inconsistent sizes, is an invalid argument.
struct ProjectionProblem {
  Eigen::MatrixXd g;   // (m x n)
  Eigen::VectorXd h;   // (m)
  Eigen::VectorXd lb;  // (n) or empty
  Eigen::VectorXd ub;  // (n) or empty
};

struct ProjectorOptions {
  // Which solver computes a'.
  ProjectionBackend backend = ProjectionBackend::kExact;
  // Workspace sizes, fixed at construction (the exact back end never allocates after it): the
  // largest action dimension n and number of rows m of G that Project accepts. Defaults cover
  // the small action spaces of the shielded tasks (n <= 8, m <= 16).
  int max_dim = 8;
  int max_constraints = 16;
  // A candidate a' is accepted when every constraint holds to within
  // feasibility_tolerance * (1 + ||a||_inf), violations measured as distances (rows of G divided
  // by their norms). 1e-9 keeps a' safe to well below any physical resolution.
  double feasibility_tolerance = 1e-9;
  // ... and its KKT residual (CheckProjection) is at most kkt_tolerance * (1 + ||a||_inf). The
  // exact solver reaches ~1e-15; 1e-7 leaves room for the iterative back ends (SLSQP, Ceres'
  // trust region on the NNLS) whose solutions agree with the exact one to ~1e-9.
  double kkt_tolerance = 1e-7;
  // Iteration cap of the exact solver (each iteration adds or drops one constraint; it
  // terminates in finitely many, typically <= 2 (m + 2n)) and of SLSQP (function evaluations,
  // per run). The Ceres back end's NNLS is finite by construction (capped at 3 (m + 2n) + 3
  // rounds, two Ceres iterations per subproblem).
  int max_iterations = 500;

  core::Status Validate() const;
};

// a' and its certificate. Multipliers refer to the original (unnormalised) rows of G.
struct ProjectionResult {
  Eigen::VectorXd action;    // (n) a'
  Eigen::VectorXd mu;        // (m) multipliers of G a' <= h, >= 0
  Eigen::VectorXd nu_upper;  // (n) multipliers of a' <= ub, >= 0
  Eigen::VectorXd nu_lower;  // (n) multipliers of a' >= lb, >= 0
  // Constraints with a positive multiplier (exact back end: its final working set), encoded as
  // i (row i of G), m + j (upper bound j), m + n + j (lower bound j); ascending order. Empty
  // when a was already safe.
  std::vector<int> active_set;
  double kkt_residual = 0;   // max of |stationarity|_inf, negative multipliers, complementarity
  double max_violation = 0;  // largest constraint violation of a' as a distance, >= 0
  double distance = 0;       // ||a' - a||_2
  int iterations = 0;        // back-end iterations (0 when a was already safe)
  bool intervened = false;   // a' != a

  // Sizes the vectors (no allocation when the sizes are unchanged) and reserves active_set.
  void Resize(int n, int m);
};

// Evaluates the KKT conditions of `result` (action and multipliers) for (P), fills
// result->kkt_residual, ->max_violation and ->distance, and returns kNumerical when a tolerance
// of `options` is exceeded. Complementarity is measured as min(multiplier, slack) per
// constraint, both in distance units (rows of G normalised), so every term of the residual is a
// distance. Allocation-free.
core::Status CheckProjection(const ProjectionProblem& problem, core::ConstVectorRef<double> a,
                             const ProjectorOptions& options, ProjectionResult* result);

// Solves (P) with the back end of its options. Not thread-safe (one workspace); use one
// Projector per thread.
class Projector {
 public:
  // options must be valid (options.Validate()); invalid options are a bug (TS_CHECK).
  explicit Projector(const ProjectorOptions& options = {});
  ~Projector();
  Projector(Projector&&) noexcept;
  Projector& operator=(Projector&&) noexcept;

  const ProjectorOptions& options() const { return options_; }

  // Projects a onto the safe set of `problem` into *out. Returns kInfeasible for an empty set,
  // kInvalidArgument for malformed input (sizes, NaN, n > max_dim, m > max_constraints) and
  // kNumerical if the back end failed or its answer did not pass CheckProjection; *out holds a
  // checked projection only when the status is ok. A safe a is returned unchanged (bit for bit)
  // without calling the back end. With the exact back end this does not allocate once *out has
  // the right sizes (after one call of the same n and m, or out->Resize(n, m)).
  core::Status Project(const ProjectionProblem& problem, core::ConstVectorRef<double> a,
                       ProjectionResult* out);
  // Convenience form that allocates its result.
  core::Result<ProjectionResult> Project(const ProjectionProblem& problem,
                                         core::ConstVectorRef<double> a);

  struct Workspace;  // back-end scratch, defined in the .cpp files

 private:
  ProjectorOptions options_;
  std::unique_ptr<Workspace> ws_;
};

}  // namespace tailsafe::shields

#endif  // TAILSAFE_SHIELDS_PROJECTION_H_
