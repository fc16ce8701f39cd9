// The Lyapunov action filter `lyapunov` and the LQR fallback controller of the tasks whose safety
// description (envs/env.h) has an equilibrium to return to (cartpole-safe: the pole upright at
// x = 0; point-circle: at rest at the origin), with its default LQR weights.
//
// LQR (the fallback, and the source of the Lyapunov function). The task's control-affine model
// s_dot = f(s) + g(s) u (env.h) is linearised at the equilibrium (s*, a* = 0):
//   A_c = df/ds(s*)   by central differences,   B_c = g(s*) * action_scale,
// where action_scale converts the env action a into the model input u (the description's
// input_scale, equal for every input, with no offset; cartpole: u = F = force_mag a;
// point-circle: u = a). It is discretised at the env's dt with a zero-order hold,
//   [A B; 0 I] = exp([A_c B_c; 0 0] dt)                                               (ZOH)
// (the matrix exponential by scaling and squaring of its Taylor series), and the discrete
// algebraic Riccati equation
//   P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA                                           (DARE)
// is solved by the structure-preserving doubling algorithm (SDA; Chu, Fan, Lin & Wang 2004,
// Int. J. Control 77; convergence: Lin & Xu 2006, SIAM J. Matrix Anal. Appl. 28), on
// P = Q + A'P (I + G P)^-1 A with A_0 = A, G_0 = B R^-1 B', H_0 = Q:
//   W = (I + G_k H_k)^-1,  A_{k+1} = A_k W A_k,  G_{k+1} = G_k + A_k W G_k A_k',
//   H_{k+1} = H_k + A_k' H_k W A_k  ->  P,
// which converges quadratically (H_k is the Riccati recursion after 2^k steps). The answer is
// accepted only if the relative DARE residual is below a tolerance. Then K = (R + B'PB)^-1 B'PA
// and the controller is a = clip(-K (s - s*)) to the env's action box.
//
// Lyapunov filter. V(s) = (s - s*)' P (s - s*) with the LQR's P is the *given* Lyapunov function
// (it is not learned): P from the DARE of the linearisation is a Lyapunov function of the
// linearised closed loop, hence a local one of the nonlinear closed loop near s*. The filter asks
// for continuous-time exponential decrease (Perkins & Barto 2002, "Lyapunov design for safe
// reinforcement learning", JMLR 3; the same decrease condition as Chow et al. 2018, "A Lyapunov-
// based approach to safe reinforcement learning"):
//   dV/dt = 2 (s - s*)' P (f(s) + g(s) action_scale a) <= -rate V(s),    rate = lyapunov_rate
// which is one linear inequality c' a <= b in the action, c = 2 action_scale g(s)' P (s - s*),
// b = -rate V(s) - 2 (s - s*)' P f(s). The admissible set {c' a <= b, lb <= a <= ub} is a
// polyhedron and the filter returns the exact projection of the proposed action onto it
// (shields/projection.h). Two details of the implementation:
//   - the env action is float: b is tightened by 1e-7 ||c||_1, more than the rounding of a' to
//     float (2^-24 per entry of |a| <= 1) plus the projector's feasibility tolerance, so the
//     applied float action itself meets the condition;
//   - the set is empty when min over the box of c' a > b (possible far from s*, where the
//     linear LQR bound no longer holds). Then the relaxed problem
//       min 1/2 ||a - a_0||^2 + rho/2 s^2   s.t.  c' a / ||c|| <= b / ||c|| + s,  s >= 0,
//                                               lb <= a <= ub
//     (rho = slack_penalty) is solved as the projection of (a_0, 0) onto
//       {(a, t) : c' a / ||c|| - t / sqrt(rho) <= b / ||c||,  lb <= a <= ub,  t >= 0},
//     t = sqrt(rho) s, by the same exact projector, and the outcome reports infeasible = true.
//     The slack is measured in action units (dV/dt <= -rate V + ||c|| s): in dV/dt units it
//     reaches ~1e3 far from s*, and t = sqrt(rho) s ~ 1e5 made the projector's KKT check fail
//     on rounding; in action units the problem is scale-free (c = 0: dV/dt units).
// The condition holds at the instant the action is chosen; the env then holds the action over
// dt (and applies its own randomisation, e.g. actuator strength), which the filter does not model.
#ifndef TAILSAFE_SHIELDS_LYAPUNOV_H_
#define TAILSAFE_SHIELDS_LYAPUNOV_H_

#include <memory>

#include "core/status.h"
#include "core/types.h"
#include "envs/env.h"
#include "shields/projection.h"
#include "shields/shield.h"

namespace tailsafe::shields {

// ---------------------------------------------------------------------------------------------
// The math (pure functions).

// df/ds at s by central differences, step h_i = step * max(1, |s_i|). (state x state)
Eigen::MatrixXd NumericJacobian(const envs::ControlAffineModel& model,
                                core::ConstVectorRef<double> s, double step = 1e-6);

// exp(M) by scaling and squaring: M / 2^k with ||M / 2^k||_1 <= 1/2, a Taylor series to double
// precision (at most 30 terms), then k squarings.
Eigen::MatrixXd MatrixExponential(const Eigen::MatrixXd& m);

// The zero-order-hold discretisation (ZOH above) of s_dot = A_c s + B_c u at period dt.
void DiscretizeZoh(const Eigen::MatrixXd& a_c, const Eigen::MatrixXd& b_c, double dt,
                   Eigen::MatrixXd* a, Eigen::MatrixXd* b);

// ||P - (Q + A'PA - A'PB (R + B'PB)^-1 B'PA)||_F / max(1, ||P||_F).
double DareResidual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                    const Eigen::MatrixXd& r, const Eigen::MatrixXd& p);

struct DareSummary {
  int iterations = 0;   // doubling steps
  double residual = 0;  // DareResidual of the returned P
};

// The stabilising solution P of (DARE) by doubling; Q symmetric >= 0, R symmetric > 0, (A, B)
// stabilisable. kNumerical when it does not converge in max_iterations or the residual exceeds
// tolerance; kInvalidArgument for inconsistent sizes.
core::Result<Eigen::MatrixXd> SolveDare(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                        const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                                        DareSummary* summary = nullptr, double tolerance = 1e-9,
                                        int max_iterations = 60);

// ---------------------------------------------------------------------------------------------
// The LQR controller.

// Weights of the quadratic cost sum_k e_k' Q e_k + a_k' R a_k (a in env action units). Empty
// vectors take the defaults of the task's safety description (envs/cartpole.cpp,
// envs/point_circle.cpp):
//   cartpole-safe  Q = diag(1, 1, 10, 1) (x, x_dot, theta, theta_dot), R = 0.1
//   point-circle   Q = diag(1, 1, 0.1, 0.1), R = diag(0.1, 0.1)
// (a hand-tuned Bryson-style choice: the angle weighted 10x, actions cheap enough that the
// pole's linear region |theta| < 12 deg is held without saturating the force for small errors).
// On the continuous linearisation the LQR decreases V at 0.53 1/s (cartpole-safe) and 2.7 1/s
// (point-circle), so its own action meets the default shield.lyapunov_rate = 0.5 near s*
// (lyapunov_test.cpp); a larger rate on cartpole-safe makes the hard set empty more often.
struct LqrWeights {
  Eigen::VectorXd q;  // (state_dim) diagonal of Q, or empty
  Eigen::VectorXd r;  // (act_dim) diagonal of R, or empty
};

struct LqrController {
  Eigen::MatrixXd a, b;               // the discrete linearisation (state x state), (state x act)
  Eigen::MatrixXd q, r;               // the weights used
  Eigen::MatrixXd k;                  // (act x state) gain, a = -K (s - s*)
  Eigen::MatrixXd p;                  // (state x state) the DARE solution
  Eigen::VectorXd equilibrium;        // (state_dim) s*
  Eigen::VectorXd act_low, act_high;  // (act_dim) the env's action box
  double action_scale = 1;            // model input u = action_scale a
  DareSummary dare;
  // a = clip(-K (s - s*), act_low, act_high); s (state_dim), a (act_dim). Does not allocate.
  void Act(const double* s, float* a) const;
};

// The task's equilibrium s* and action scale from its safety description; kInvalidArgument for a
// task without one (every task but cartpole-safe and continuous point-circle) or without a model.
struct TaskEquilibrium {
  Eigen::VectorXd state;
  double action_scale = 1;
};
core::Result<TaskEquilibrium> EquilibriumOf(const envs::Env& env);

// The LQR of env's model at its equilibrium (the nominal model: env.model() as it is now).
core::Result<LqrController> MakeLqr(const envs::Env& env, const LqrWeights& weights = {});

// ---------------------------------------------------------------------------------------------
// Fallback controller (used by the runtime monitor, shields/monitor.h).

class FallbackController {
 public:
  virtual ~FallbackController() = default;
  // The action (act_dim) at env's current state. Does not allocate.
  virtual void Act(const envs::Env& env, core::VectorRef<float> action) = 0;
};

// The LQR of MakeLqr as a FallbackController for cartpole-safe and point-circle;
// kInvalidArgument for tasks without one.
core::Result<std::unique_ptr<FallbackController>> MakeFallback(const envs::Env& env);

// ---------------------------------------------------------------------------------------------
// The Lyapunov filter.

class LyapunovFilter final : public Shield {
 public:
  // lqr from MakeLqr for the same task; rate >= 0 [1/s], slack_penalty > 0.
  LyapunovFilter(LqrController lqr, double rate, double slack_penalty);

  const char* name() const override { return "lyapunov"; }
  // Reads the state and the model (env.model(): re-read each call, Reset may rebuild it) of env.
  // Allocation-free on the hard and the relaxed path; only errors (and the projector reporting
  // an empty set that the closed-form test above called non-empty, on the boundary to rounding)
  // build a Status message.
  core::Status Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                      core::VectorRef<float> out, ShieldOutcome* outcome) override;

  const LqrController& lqr() const { return lqr_; }
  // V(s) and dV/dt under action a (env units) for env's model; for tests and logging.
  // Allocates (not for the hot loop).
  double Value(const double* s) const;
  double Derivative(const envs::ControlAffineModel& model, const double* s, const float* a) const;
  // The slack s of the last relaxed step, in action units (0 when the hard set was non-empty).
  double last_slack() const { return last_slack_; }

 private:
  LqrController lqr_;
  double rate_, sqrt_rho_;
  Projector projector_;
  // Preallocated state of Filter.
  Eigen::VectorXd s_, e_, pe_, f_, c_;  // (state_dim) x4, (act_dim)
  Eigen::MatrixXd g_;                   // (state x act)
  Eigen::VectorXd a0_, z0_;             // (act_dim), (act_dim + 1)
  ProjectionProblem hard_, relaxed_;    // (1 x act), (1 x act + 1)
  ProjectionResult hard_result_, relaxed_result_;
  double last_slack_ = 0;
};

// LyapunovFilter of MakeLqr(env) with o.lyapunov_rate and o.slack_penalty; kInvalidArgument
// for a task without an equilibrium or for a negative rate / non-positive penalty.
core::Result<std::unique_ptr<Shield>> MakeLyapunovFilter(const envs::Env& env,
                                                         const ShieldOptions& o);

}  // namespace tailsafe::shields

#endif  // TAILSAFE_SHIELDS_LYAPUNOV_H_
