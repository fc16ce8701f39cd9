// The exact back end: Goldfarb & Idnani's dual active-set method for strictly convex QPs
// (D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly convex
// quadratic programs", Math. Programming 27:1-33, 1983), specialised to the projection
// objective 1/2 ||x - a||^2, whose Hessian is the identity.
//
// Why the dual method rather than the primal active-set method (Nocedal & Wright, Alg. 16.3):
// it starts from the unconstrained minimiser x = a, so it needs no feasible starting point
// (no phase-1 LP); every iterate is dual feasible, and an empty feasible set is detected by the
// method itself, with a Farkas certificate, when a violated constraint cannot be added.
//
// With normals written as in the paper, n_k = -c_k for our rows c_k^T x <= d_k
// (n_k^T x >= b_k, b_k = -d_k), and N the matrix of the q active normals, the factorisation
// N = J_1 R (J = [J_1 J_2] orthogonal, R upper triangular; J = L^-T Q with L = I here) gives
// for a violated row p (step 2(a) of the paper)
//   z = J_2 J_2^T n_p          the primal step direction (component of n_p outside span N),
//   r = R^{-1} J_1^T n_p       minus the dual step direction,
// and the step lengths
//   t1 = min_{j: r_j > 0} u_j / r_j         (partial step: an active constraint leaves),
//   t2 = -s_p(x) / (z^T n_p)  if z != 0     (full step: row p becomes active).
// z = 0 and no r_j > 0 means n_p = N r with r <= 0: y = (1 at p, -r on the active rows) >= 0
// has C^T y = 0 and d^T y < 0, a Farkas certificate that the set is empty (step 2(c)(i)).
// Constraints are added and dropped by Givens rotations of J and R (the paper's section 4 and
// Powell's implementation; the layout follows QuadProg++ by L. Di Gaspero).
//
// Decisions: the most violated row enters (largest distance, rows are normalised); a row counts
// as violated when its distance exceeds kSelect (1 + ||a||_inf) with kSelect = 1e-12, so rounding
// at an active row does not re-enter it; z counts as zero when ||z|| <= kDependent = 1e-10 (the
// sine of the angle between n_p and the span of the active normals), so nearly dependent rows
// are treated as dependent rather than giving a step of length ~ 1 / ||z||^2. All arithmetic
// runs in the preallocated ExactWorkspace: no allocation.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "shields/projection_internal.h"

namespace tailsafe::shields::internal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kSelect = 1e-12;
constexpr double kDependent = 1e-10;

// Givens rotation (c, s) with c a + s b = hypot(a, b), -s a + c b = 0.
struct Givens {
  double c = 1, s = 0, h = 0;
  Givens(double a, double b) {
    h = std::hypot(a, b);
    if (h > 0) c = a / h, s = b / h;
  }
};

// Adds n_p with d = J^T n_p: rotates d(q..n-1) into d(q) (updating J's columns), then R's new
// column is d(0..q).
void AddConstraint(int n, int q, ExactWorkspace* ws) {
  Eigen::MatrixXd& j = ws->j;
  Eigen::VectorXd& d = ws->d;
  for (int col = n - 1; col > q; --col) {
    if (d(col) == 0) continue;
    const Givens g(d(col - 1), d(col));
    d(col - 1) = g.h;
    d(col) = 0;
    for (int i = 0; i < n; ++i) {
      const double t1 = j(i, col - 1), t2 = j(i, col);
      j(i, col - 1) = g.c * t1 + g.s * t2;
      j(i, col) = -g.s * t1 + g.c * t2;
    }
  }
  for (int i = 0; i <= q; ++i) ws->r(i, q) = d(i);
}

// Removes the active constraint at position l of q: shifts R's columns left and restores the
// triangle with Givens rotations on rows (k, k+1), applied to J's columns as well.
void DropConstraint(int n, int q, int l, ExactWorkspace* ws) {
  Eigen::MatrixXd& j = ws->j;
  Eigen::MatrixXd& r = ws->r;
  ws->in_active(ws->active(l)) = 0;
  for (int k = l; k < q - 1; ++k) {
    ws->active(k) = ws->active(k + 1);
    ws->u(k) = ws->u(k + 1);
    for (int i = 0; i <= k + 1; ++i) r(i, k) = r(i, k + 1);
  }
  for (int k = l; k < q - 1; ++k) {
    const Givens g(r(k, k), r(k + 1, k));
    r(k, k) = g.h;
    r(k + 1, k) = 0;
    for (int col = k + 1; col < q - 1; ++col) {
      const double t1 = r(k, col), t2 = r(k + 1, col);
      r(k, col) = g.c * t1 + g.s * t2;
      r(k + 1, col) = -g.s * t1 + g.c * t2;
    }
    for (int i = 0; i < n; ++i) {
      const double t1 = j(i, k), t2 = j(i, k + 1);
      j(i, k) = g.c * t1 + g.s * t2;
      j(i, k + 1) = -g.s * t1 + g.c * t2;
    }
  }
}

double Violation(const Rows& rows, int k, const Eigen::VectorXd& x) {
  return rows.c.row(k).head(rows.n).dot(x.head(rows.n)) - rows.d(k);
}

}  // namespace

void ExactWorkspace::Reserve(int max_dim, int max_constraints) {
  j.setZero(max_dim, max_dim);
  r.setZero(max_dim, max_dim);
  x.setZero(max_dim);
  d.setZero(max_dim);
  z.setZero(max_dim);
  step_r.setZero(max_dim);
  u.setZero(max_dim);
  active.setZero(max_dim);
  in_active.setZero(max_constraints + 2 * max_dim);
}

core::Status SolveExact(const Rows& rows, core::ConstVectorRef<double> a,
                        const ProjectorOptions& options, ExactWorkspace* ws,
                        ProjectionResult* out) {
  const int n = rows.n;
  Eigen::MatrixXd& j = ws->j;
  Eigen::MatrixXd& r = ws->r;
  Eigen::VectorXd &x = ws->x, &d = ws->d, &z = ws->z, &step = ws->step_r, &u = ws->u;
  // Step 0: x = unconstrained minimiser a, no active constraints, J = I.
  j.topLeftCorner(n, n).setIdentity();
  x.head(n) = a;
  ws->in_active.head(rows.count).setZero();
  const double select = kSelect * (1 + a.lpNorm<Eigen::Infinity>());
  int q = 0, iterations = 0;
  for (;;) {
    // Step 1: the most violated inactive row enters; none -> x is optimal.
    int p = -1;
    double viol_p = select;
    for (int k = 0; k < rows.count; ++k) {
      if (ws->in_active(k)) continue;
      const double v = Violation(rows, k, x);
      if (v > viol_p) viol_p = v, p = k;
    }
    if (p < 0) break;
    double u_p = 0;  // multiplier of row p while it is being added
    for (;;) {
      // Step 2(a): d = J^T n_p with n_p = -c_p; z = J_2 d_2; r = R^{-1} d_1.
      if (++iterations > options.max_iterations)
        return core::NumericalError("exact projection: no convergence in " +
                                    std::to_string(options.max_iterations) + " iterations");
      for (int i = 0; i < n; ++i) d(i) = -rows.c.row(p).head(n).dot(j.col(i).head(n));
      double zz = 0;
      for (int i = q; i < n; ++i) zz += d(i) * d(i);
      for (int i = 0; i < n; ++i) {
        double s = 0;
        for (int k = q; k < n; ++k) s += j(i, k) * d(k);
        z(i) = s;
      }
      for (int i = q - 1; i >= 0; --i) {
        double s = d(i);
        for (int k = i + 1; k < q; ++k) s -= r(i, k) * step(k);
        step(i) = s / r(i, i);
      }
      // Step 2(b): partial step t1 (an active row's multiplier reaches zero) and full step t2.
      double t1 = kInf;
      int leave = -1;
      for (int i = 0; i < q; ++i)
        if (step(i) > 0 && u(i) / step(i) < t1) t1 = u(i) / step(i), leave = i;
      const bool primal = zz > kDependent * kDependent;
      const double t2 = primal ? viol_p / zz : kInf;  // -s_p(x) / (z^T n_p), z^T n_p = ||d_2||^2
      // Step 2(c).
      if (!primal && leave < 0) {
        if (viol_p > 0)
          return core::Infeasible("exact projection: the constraints have no common point");
        // Only after a partial step that rounding turned into a full one: row p holds and
        // n_p = N r, so its multiplier folds into the active ones (keeps stationarity).
        for (int i = 0; i < q; ++i) u(i) = std::max(0.0, u(i) + u_p * step(i));
        break;
      }
      const double t = std::min(t1, t2);
      if (primal) x.head(n) += t * z.head(n);
      for (int i = 0; i < q; ++i) u(i) -= t * step(i);
      u_p += t;
      if (primal && t2 <= t1) {
        // Full step: row p joins the active set.
        AddConstraint(n, q, ws);
        u(q) = u_p;
        ws->active(q) = p;
        ws->in_active(p) = 1;
        ++q;
        break;
      }
      // Partial step: the blocking row leaves; row p is still violated (by less).
      DropConstraint(n, q, leave, ws);
      --q;
      // In exact arithmetic row p is still violated (by less); a rounding-level "feasible"
      // makes the next full step of length 0.
      viol_p = std::max(0.0, Violation(rows, p, x));
    }
  }
  // Result: a' = x; multipliers of the active rows, de-normalised.
  out->action = x.head(n);
  for (int i = 0; i < q; ++i) SetRowMultiplier(rows, ws->active(i), std::max(0.0, u(i)), true, out);
  out->iterations = iterations;
  return core::Status::Ok();
}

}  // namespace tailsafe::shields::internal
