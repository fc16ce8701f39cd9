// safety-layer: the learned linear safety layer of G. Dalal, K. Dvijotham, M. Vecerik, T. Hester,
// C. Paduraru, Y. Tassa, "Safe exploration in continuous action spaces" (2018), as a Shield.
//
// Signals. Dalal et al. constrain continuous per-state signals c_i(s) <= C_i, not the tasks' 0/1
// step costs. Each supported task gets two signals on the constrained coordinate x with rate v:
//   c_1 = x + tau v,   c_2 = -(x + tau v),   C_1 = C_2 = wall - margin,
// with wall the task's cost limit (|x| > wall costs) and tau = ShieldOptions::
// safety_layer_horizon. The look-ahead tau is needed because the action changes x only through
// v (relative degree 2): for c = x the one-step gradient g is O(dt^2) ~ 0 and the layer could
// not act in time. Keeping x + tau v <= C keeps x <= C as well (x approaches C no faster than
// exp(-t / tau)). Tasks: cartpole-safe (x, x_dot; wall = cost_x_limit) and point-circle (x, u;
// wall = wall_x); any other task is kInvalidArgument.
//
// Model. c_i(s') ~ c_i(s) + d_i(s) + g_i(s)^T a (Dalal et al.'s linear safety-signal
// model has no d_i; see ShieldOptions::safety_layer_drift), learned from
// ShieldOptions::exploration_steps steps of uniformly random actions in a second instance of the
// task. Where Dalal et al. train one network per signal on the squared error of this linearised
// model, we fit the same loss by ridge least squares on fixed features: d_i(s) = w_i^T phi(s),
// g_i(s) = W_i phi(s), with phi(s) = (1, z, z_j z_k for j <= k) and z the state standardised on the
// data. The loss is then convex with a closed-form minimiser (no training schedule, no seed
// dependence beyond the data), and quadratic features cover the tasks' gains (point mass: constant;
// cart-pole: cos(theta) terms). Without d_i (Dalal's model) the drift, e.g. dt u for point-circle,
// is unexplained variance: g is still unbiased under zero-mean random actions, but the layer then
// ignores where the drift carries c during the step. The held-out R^2 (last 20% of the data) is
// r_squared(i).
//
// Correction (Filter). With c, d, g evaluated at the true state (Env::GetState) the action
// a* = argmin 1/2 ||a - mu||^2 s.t. g_i^T a <= C_i - c_i(s) - d_i(s), where mu is the proposed
// action clipped to the action box (the env applies the clipped action). When mu meets every
// constraint the proposal is returned unchanged, bit for bit (out of the box included: the env
// clips it). Otherwise Dalal's closed form with the largest
// multiplier (eq. 6, SafetyLayerMultiplier) is taken when it meets every constraint and the box;
// if not (several constraints active, or the box cut the correction) the exact projection onto
// the constraints and the box (shields/projection.h) is used. When even that set is empty the
// layer reports infeasible and softens the most violated constraint with the slack penalty rho
// of ShieldOptions::slack_penalty: a = clip(mu - rho g_i), the exact minimiser over the box of
// 1/2 ||a - mu||^2 + rho max(0, violation_i) (full effort against it for the default rho). Filter
// does not allocate on feasible steps (an empty set is reported by the projector in a Status, whose
// message allocates).
#ifndef TAILSAFE_SHIELDS_LEARNED_SAFETY_LAYER_H_
#define TAILSAFE_SHIELDS_LEARNED_SAFETY_LAYER_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "core/status.h"
#include "core/types.h"
#include "envs/env.h"
#include "shields/projection.h"
#include "shields/shield.h"

namespace tailsafe::shields {

// The learned model of the signals, immutable after the fit.
struct LearnedSignalModel {
  int state_dim = 0, act_dim = 0, num_signals = 0;
  int position = 0, velocity = 0;           // state indices of x and v
  double horizon = 0;                       // [s] tau
  std::vector<double> sign;                 // (K) c_i = sign_i (x + tau v)
  Eigen::VectorXd limit;                    // (K) C_i
  Eigen::VectorXd state_mean, state_scale;  // (state_dim) z = (s - mean) / scale
  // (K (1 + act_dim) x num_features): rows i (1 + act_dim) + 0 = w_i (drift), + 1 + j = row j of
  // W_i (gain of action entry j).
  Eigen::MatrixXd coef;
  Eigen::VectorXd r_squared;  // (K) held-out R^2 of c_i(s') - c_i(s)
  int num_samples = 0;        // transitions recorded (train + held out)
};

// c_i(s), d_i(s) and g_i(s) at one state.
struct SignalLinearisation {
  Eigen::VectorXd c;  // (K)
  Eigen::VectorXd d;  // (K) drift
  Eigen::MatrixXd g;  // (act_dim x K) column i = g_i(s)
};

class LearnedSafetyLayer final : public Shield {
 public:
  // Use MakeLearnedSafetyLayer; `model` must be a fit for env's task, slack_penalty > 0.
  LearnedSafetyLayer(const envs::EnvSpec& spec, LearnedSignalModel model, double slack_penalty);

  const char* name() const override { return "safety-layer"; }
  core::Status Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                      core::VectorRef<float> out, ShieldOutcome* outcome) override;

  const LearnedSignalModel& model() const { return model_; }
  int num_signals() const { return model_.num_signals; }
  double r_squared(int i) const { return model_.r_squared(i); }
  // Steps on which the projector failed numerically (handled like an infeasible step).
  std::int64_t numerical_failures() const { return numerical_failures_; }
  // The model at state s (state_dim); allocates (for tests and diagnostics).
  SignalLinearisation Linearise(const double* s) const;

 private:
  // Fills state_-dependent buffers: c_, rhs_ (C - c - d) and gt_ (g_i as columns).
  void Evaluate();

  LearnedSignalModel model_;
  double slack_penalty_;     // rho of the infeasible step
  Eigen::VectorXd lb_, ub_;  // (act_dim) action box
  Projector projector_;
  // Preallocated scratch.
  Eigen::VectorXd state_, z_;    // (state_dim) s and its standardisation
  Eigen::VectorXd phi_;          // (num_features)
  Eigen::VectorXd pred_;         // (K (1 + act_dim)) coef phi
  Eigen::VectorXd c_, rhs_;      // (K)
  Eigen::MatrixXd gt_;           // (act_dim x K)
  Eigen::VectorXd mu_, action_;  // (act_dim)
  ProjectionProblem problem_;    // rows g_i^T, h = rhs, box lb/ub
  ProjectionResult projection_;
  std::int64_t numerical_failures_ = 0;
};

// Builds the layer for env's task: kInvalidArgument for a task without signals (named in the
// message), a discrete task, a missing model/state, explore == nullptr or of another task, or
// unusable options; kNumerical if the fit is not finite. Steps *explore (Seed, Reset, Step)
// with uniformly random actions from streams split off options.seed.
core::Result<std::unique_ptr<Shield>> MakeLearnedSafetyLayer(const envs::Env& env,
                                                             const ShieldOptions& options,
                                                             envs::Env* explore);

}  // namespace tailsafe::shields

#endif  // TAILSAFE_SHIELDS_LEARNED_SAFETY_LAYER_H_
