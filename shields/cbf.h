// Control barrier function filters on the tasks' analytic models (envs/env.h ControlAffineModel,
// s_dot = f(s) + g(s) u, with the model input u = u0 + diag(scale) a affine in the env action a).
//
// Each safe set is an intersection of linear barriers on the model state, h_i(s) = b_i - n_i's
// >= 0 (positions and angles: the cart position, the point's x between the walls, the drone's
// roll and pitch). For relative degree 1 the filter keeps  h_dot + k1 h >= 0  (Ames et al.
// 2017, exponential CBF). For relative degree 2 (the input enters h only through its second
// derivative) it is the high-order / exponential CBF of Nguyen & Sreenath 2016 and Xiao & Belta
// 2019: with psi_1 = h_dot + k1 h,
//     psi_1_dot + k2 psi_1 >= 0  <=>  L_f^2 h + L_g L_f h u + (k1 + k2) L_f h + k1 k2 h >= 0,
// which makes {h >= 0, psi_1 >= 0} forward invariant. The Lie derivatives of the linear h come
// from the model itself: L_f h = -n'f(s), L_f^2 h = -n'J_f(s) f(s), L_g L_f h = -n'J_f(s) g(s),
// the Jacobian-vector products J_f v by central differences of f along v (no hand-written
// derivatives per task). Each step solves
//     a' = argmin ||a - a_proposed||^2  s.t.  the rows above (linear in a),  act_low <= a <=
//     act_high
// with the exact projection (shields/projection.h). Only when that set is empty (the input bound
// cannot meet the barrier condition) is a slack s >= 0 added to every row with penalty rho s^2
// (min ||a - a0||^2 + rho s^2, posed as a projection in (a, sqrt(rho) s)); that step is counted
// as infeasible. Continuous-time conditions applied with a zero-order hold at the env's dt hold
// up to O(dt^2); the barrier is placed `margin` inside the cost limit to absorb that.
// Tasks: cartpole-safe (|x| <= cost_x_limit, degree 2), point-circle (|x| <= wall_x, degree 2),
// drone-landing (|roll|, |pitch| <= acos(sqrt(cos tilt_limit)), so that the tilt
// acos(cos roll cos pitch) stays within tilt_limit; degree 2 in the rotor thrusts, with the
// motor lag outside the model), safe-navigation (one time-varying barrier per moving obstacle,
// h_i = ||p - o_i(t)||^2 - (R_i + margin)^2 with R_i = obstacle + robot radius + d_safe, so h_i >=
// 0 means no cost; with r = p - o_i, w = v - o_i_dot and the obstacle's acceleration o_i_ddot =
// -omega_i^2 (o_i - c_i) of its sinusoid:
//   h_dot = 2 r'w,  h_ddot = 2 ||w||^2 + 2 r'(a_max a - o_i_ddot),
// the same degree-2 condition, written out because h depends on time; the speed limit v_max is
// not in the model). Gains and margin: shield.k1, shield.k2, shield.margin.
#ifndef TAILSAFE_SHIELDS_CBF_H_
#define TAILSAFE_SHIELDS_CBF_H_

#include <memory>
#include <vector>

#include "shields/projection.h"
#include "shields/shield.h"

namespace tailsafe::shields {

// h(s) = b - n's with its relative degree (1 or 2).
using LinearBarrier = envs::SafetyDescription::Barrier;

// The barriers of a task, moved `margin` inwards, and the map from env action to model input.
struct CbfTask {
  std::vector<LinearBarrier> barriers;
  int num_obstacles = 0;                      // moving-disc barriers after the linear ones
  double clearance = 0;                       // R_i + margin
  double accel = 0;                           // robot acceleration per unit action
  Eigen::VectorXd input_offset, input_scale;  // (act_dim) u = offset + scale .* a
};

// The CBF task from the env's safety description (envs/env.h SafetyDescription; the tasks'
// barriers are listed above); kInvalidArgument for a task without a model or barriers, or with
// discrete actions.
core::Result<CbfTask> MakeCbfTask(const envs::Env& env, const ShieldOptions& options);

class CbfFilter final : public Shield {
 public:
  CbfFilter(CbfTask task, const envs::Env& env, const ShieldOptions& options);
  const char* name() const override { return "cbf"; }
  core::Status Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                      core::VectorRef<float> out, ShieldOutcome* outcome) override;

  // The hard problem's rows G a <= h at model state s (into problem.g, problem.h; box set at
  // construction). Exposed for the feasibility grid test.
  void Constraints(const envs::ControlAffineModel& model, const double* s,
                   ProjectionProblem* problem);
  // Whether {G a <= h, box} is non-empty at state s (runs the exact projection of a = 0).
  bool Feasible(const envs::ControlAffineModel& model, const double* s);
  // h_i(s) and psi_1 of barrier i (psi_1 = h for degree 1): the filter's invariant set is
  // where all are >= 0.
  void Invariants(const envs::ControlAffineModel& model, const double* s, double* h, double* psi1);
  // Linear barriers only (Invariants, Feasible, the grid test).
  int num_barriers() const { return static_cast<int>(task_.barriers.size()); }

 private:
  // n' J_f(s) v by central differences.
  double DirectionalDrift(const envs::ControlAffineModel& model, const double* s,
                          const Eigen::VectorXd& n, const double* v);
  // The moving-obstacle rows of safe-navigation at model state s, rows num_barriers()...
  void ObstacleConstraints(const envs::Env& env, const double* s, ProjectionProblem* problem);
  CbfTask task_;
  ShieldOptions options_;
  int state_dim_, act_dim_;
  Projector projector_, slack_projector_;
  ProjectionProblem problem_, slack_problem_;
  ProjectionResult result_, slack_result_;
  Eigen::VectorXd s_, f_, g_, tmp_, fp_, fm_, a_, slack_a_;
};

}  // namespace tailsafe::shields

#endif  // TAILSAFE_SHIELDS_CBF_H_
