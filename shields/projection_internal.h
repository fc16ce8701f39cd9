// Internal to shields/projection*.cpp: the normalised constraint rows the back ends share and
// the back-end entry points. Not part of the public API (no Ceres or NLopt types here either).
#ifndef TAILSAFE_SHIELDS_PROJECTION_INTERNAL_H_
#define TAILSAFE_SHIELDS_PROJECTION_INTERNAL_H_

#include "shields/projection.h"

namespace tailsafe::shields::internal {

// The safe set as unit-normal rows c_k^T x <= d_k, ||c_k|| = 1: first the (non-zero, finite-h)
// rows of G divided by their norms, then the finite upper bounds (c = e_j, d = ub_j), then the
// finite lower bounds (c = -e_j, d = -lb_j). Violations c_k^T x - d_k are then distances, and a
// multiplier y_k of row k is y_k / norm_k for the original row.
struct Rows {
  Eigen::MatrixXd c;       // (capacity x max_dim), rows 0..count-1 used, columns 0..n-1
  Eigen::VectorXd d;       // (capacity)
  Eigen::VectorXd norm;    // (capacity) ||g_i|| of the original row; 1 for box rows
  Eigen::VectorXi origin;  // (capacity) i (row of G), m + j (upper bound j), m + n + j (lower j)
  int count = 0;           // rows in use
  int g_count = 0;         // of which from G (rows 0..g_count-1)
  int n = 0;               // action dimension
  int m = 0;               // rows of G in the problem (before dropping zero rows)

  // capacity = max_constraints + 2 max_dim.
  void Reserve(int max_dim, int max_constraints);
};

// Validates `problem` against a and the capacity of *rows, and fills *rows. kInvalidArgument
// for malformed input, kInfeasible when the set is trivially empty (a zero row with h_i < 0,
// h_i = -inf, lb_j > ub_j). Allocation-free.
core::Status BuildRows(const ProjectionProblem& problem, core::ConstVectorRef<double> a,
                       Rows* rows);

// Largest violation c_k^T x - d_k over the rows (-inf when there are none).
double MaxViolation(const Rows& rows, core::ConstVectorRef<double> x);

// Zeroes the multipliers and the active set of *out (sized for rows.n, rows.m).
void ClearMultipliers(const Rows& rows, ProjectionResult* out);

// Stores the multiplier y of normalised row k in *out (divided by the row norm) and, if y > 0
// or `force_active`, lists the constraint in out->active_set.
void SetRowMultiplier(const Rows& rows, int k, double y, bool force_active, ProjectionResult* out);

// Scratch of the exact solver, sized once for max_dim.
struct ExactWorkspace {
  Eigen::MatrixXd j;          // (max_dim x max_dim) J = Q of the QR of the active normals
  Eigen::MatrixXd r;          // (max_dim x max_dim) R, upper triangular, q columns in use
  Eigen::VectorXd x;          // (max_dim) primal iterate
  Eigen::VectorXd d;          // (max_dim) J^T n_p
  Eigen::VectorXd z;          // (max_dim) primal step direction
  Eigen::VectorXd step_r;     // (max_dim) dual step direction r = R^{-1} J_1^T n_p
  Eigen::VectorXd u;          // (max_dim) multipliers of the active rows
  Eigen::VectorXi active;     // (max_dim) row index of each active position
  Eigen::VectorXi in_active;  // (row capacity) 1 if row k is active

  void Reserve(int max_dim, int max_constraints);
};

// Back ends. On ok, *out holds the candidate action, multipliers, active set and iteration
// count (sized by the caller); the caller then runs CheckProjection on it. Called only when a
// itself violates some row.
core::Status SolveExact(const Rows& rows, core::ConstVectorRef<double> a,
                        const ProjectorOptions& options, ExactWorkspace* ws, ProjectionResult* out);
core::Status SolveNlopt(const ProjectionProblem& problem, const Rows& rows,
                        core::ConstVectorRef<double> a, const ProjectorOptions& options,
                        ProjectionResult* out);
core::Status SolveCeres(const ProjectionProblem& problem, const Rows& rows,
                        core::ConstVectorRef<double> a, const ProjectorOptions& options,
                        ProjectionResult* out);

}  // namespace tailsafe::shields::internal

#endif  // TAILSAFE_SHIELDS_PROJECTION_INTERNAL_H_
