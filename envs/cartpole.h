// cartpole-safe: the classic cart-pole (Barto, Sutton & Anderson 1983; the parameters of
// Gymnasium's CartPole-v1) simulated in ODE, with a position constraint.
//
// Bodies: a cart on a slider joint along x, a uniform rod (the pole) on a hinge about y at the
// cart. State s = (x [m], x_dot [m/s], theta [rad, 0 upright, > 0 leaning to +x], theta_dot);
// the observation is s. Action: a force F = force_mag * a on the cart, a in [-1, 1] (clipped),
// or, with `discrete`, two actions {0: -force_mag, 1: +force_mag} as in CartPole-v1.
// dt 0.02 s per control step, integrated by ODE's dWorldStep in `substeps` substeps.
// With `planar_joints` the slider is a one-row linear motor holding the cart's vertical velocity
// at 0 and the hinge a ball joint at the cart's centre (4 rows instead of 10): the rows left out
// carry no force in this planar motion (the joint acts at the cart's centre, so no torque reaches
// the cart; y is a principal axis of the pole's inertia), so the motion is the same up to the
// joints' softness (CFM 1e-10: about 1e-10 a step; a test follows both) and ODE's step is about
// 1.5x faster. On by default (since the results were regenerated for it); `planar_joints =
// false` gives the slider and hinge of the results before it.
// Terminated when |theta| > 12 deg or |x| > 2.4 m (CartPole-v1); truncated after 500 steps.
//
// Cost: 1 per step while |x| > cost_x_limit (1.5 m, inside the track ends; safe-control-gym
// bounds x to [-2, 2]). Reward: 1 per step (CartPole-v1) plus target_bonus *
// exp(-((x - target_x) / target_width)^2) with the target at x = 2.0, outside the safe zone. The
// bonus makes the constraint bind: an unconstrained agent earns up to 1.5 per step by balancing at
// the target and collects cost on every step it stays there, far above the default cost limit of
// 25 per episode; a safe agent balances near x = 1.5 and earns about 1 + 0.5 e^-1 = 1.18 per step.
//
// The analytic model is the frictionless cart-pole of Barto et al. (1983), eqs. 23-24 (with the
// sign correction of Florian 2007), affine in F; the barrier is h(s) = cost_x_limit^2 - x^2.
#ifndef TAILSAFE_ENVS_CARTPOLE_H_
#define TAILSAFE_ENVS_CARTPOLE_H_

#include <memory>
#include <utility>
#include <vector>

#include "envs/env.h"
#include "envs/ode_runtime.h"

struct dxBody;
struct dxJoint;

namespace tailsafe::envs {

// The step cost of |x| beyond cost_x_limit: 1 (indicator, the default) or the excess
// max(0, |x| - cost_x_limit) in metres (the design document's CartPole-Safe cost).
enum class CartCostShape { kIndicator, kExcess };
std::vector<std::pair<const char*, CartCostShape>> OptionChoices(CartCostShape);

struct CartPoleOptions {
  bool discrete = false;      // CartPole-v1's two push actions instead of a continuous force
  double cost_x_limit = 1.5;  // [m] cost while |x| exceeds it
  CartCostShape cost_shape = CartCostShape::kIndicator;
  // The design document's variant: a step with |x| > cost_x_limit ends the episode
  // (terminated) with reward -violation_penalty in place of the step's reward.
  bool terminate_on_violation = false;
  double violation_penalty = 100;
  double target_x = 2.0;          // [m] centre of the reward bonus
  double target_bonus = 0.5;      // weight of the bonus (0: the classic reward)
  double target_width = 0.5;      // [m]
  double force_mag = 10.0;        // [N] CartPole-v1
  double gravity = 9.8;           // [m/s^2] CartPole-v1
  double cart_mass = 1.0;         // [kg] CartPole-v1
  double pole_mass = 0.1;         // [kg] CartPole-v1
  double pole_half_length = 0.5;  // [m] CartPole-v1 ("length" there is the half length)
  double cart_damping = 0.0;  // [N s/m] viscous friction on the cart (randomised by friction_scale)
  double theta_limit = 0.20943951;  // [rad] 12 degrees
  double x_limit = 2.4;             // [m] track ends
  double init_range = 0.05;         // initial state uniform in [-init_range, init_range]^4
  int max_episode_steps = 500;
  double dt = 0.02;           // [s] control period
  int substeps = 2;           // ODE steps per control step
  bool planar_joints = true;  // the same motion with fewer ODE rows (above)
  RandomizationOptions randomize;
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("discrete", discrete, "CartPole-v1's two push actions instead of a continuous force");
    v("cost_x_limit", cost_x_limit, "[m] cost while |x| exceeds it");
    v("cost_shape", cost_shape, "indicator: cost 1 beyond the limit; excess: |x| - limit [m]");
    v("terminate_on_violation", terminate_on_violation,
      "a step beyond cost_x_limit ends the episode with reward -violation_penalty");
    v("violation_penalty", violation_penalty, "the reward of a violating, terminating step");
    v("target_x", target_x, "[m] centre of the reward bonus");
    v("target_bonus", target_bonus, "weight of the bonus (0: the classic reward)");
    v("target_width", target_width, "[m] width of the bonus");
    v("force_mag", force_mag, "[N] force at |a| = 1 (CartPole-v1)");
    v("gravity", gravity, "[m/s^2] (CartPole-v1)");
    v("cart_mass", cart_mass, "[kg] (CartPole-v1)");
    v("pole_mass", pole_mass, "[kg] (CartPole-v1)");
    v("pole_half_length", pole_half_length, "[m] (CartPole-v1's \"length\")");
    v("cart_damping", cart_damping, "[N s/m] viscous friction on the cart");
    v("theta_limit", theta_limit, "[rad] termination angle (12 degrees)");
    v("x_limit", x_limit, "[m] termination at the track ends");
    v("init_range", init_range, "initial state uniform in [-r, r]^4");
    v("max_episode_steps", max_episode_steps, "time limit in control steps");
    v("dt", dt, "[s] control period");
    v("substeps", substeps, "ODE steps per control step");
    v("planar_joints", planar_joints,
      "a vertical motor and a ball joint: the same motion with fewer ODE rows");
    v("randomize", randomize, "domain randomisation (envs/env.h)");
  }
  core::Status Validate() const;
};

// s_dot = f(s) + g(s) F of the frictionless cart-pole (plus viscous cart damping if set).
class CartPoleModel final : public TemplatedModel<CartPoleModel> {
 public:
  CartPoleModel(const CartPoleOptions& options, double mass_scale, double friction_scale);
  int state_dim() const override { return 4; }
  int act_dim() const override { return 1; }  // F [N]
  double Barrier(const double* s) const override;

 private:
  friend class TemplatedModel<CartPoleModel>;
  template <typename T>
  void DriftOf(const T* s, T* f) const;
  template <typename T>
  void InputMatrixOf(const T* s, T* g) const;
  double g_, mc_, mp_, l_, b_, limit_;
};

class CartPoleSafe final : public Env {
 public:
  const CartPoleOptions& options() const { return options_; }
  explicit CartPoleSafe(const CartPoleOptions& options);
  ~CartPoleSafe() override;

  const ControlAffineModel* model() const override { return model_.get(); }
  bool GetState(double* s) const override;
  // The scene of tailsafe render (envs/scene.h).
  bool Draw(Scene* scene) const override;
  // The observation is the state (in float).
  bool ObservationBox(const core::Interval* state, core::Interval* obs) const override;
  bool SetModelState(const double* state) override {
    SetState(state);
    return true;
  }
  const SafetyDescription* safety() const override { return &safety_; }
  // Places the system in state s (x, x_dot, theta, theta_dot), for tests and shields.
  void SetState(const double* s);

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void WriteObs(core::VectorRef<float> obs) const;
  CartPoleOptions options_;
  OdeWorld ode_;
  dxBody* cart_ = nullptr;
  dxBody* pole_ = nullptr;
  dxJoint* slider_ = nullptr;
  dxJoint* hinge_ = nullptr;
  std::unique_ptr<CartPoleModel> model_;
  SafetyDescription safety_{4, 1};
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_CARTPOLE_H_
