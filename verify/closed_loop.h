// A trained policy in the loop of a task's analytic model (report eq. 33-35): its action bounds
// over a box of model states, and complete checking of "every trajectory from the initial box
// stays in the safe set for H control steps" by branch and bound, with counterexamples.
//
// The controller over a box S of model states, in order:
//   o in O(S)              the task's observation of the state (envs::Env::ObservationBox, the
//                          float rounding of the observation included);
//   x = clip((o - m) s)    the frozen observation normaliser with the float constants the policy
//                          uses, each operation's float rounding enclosed (RoundedToFloat after
//                          each: rounding to nearest is monotone);
//   mu(x)                  the mean head by IBP, CROWN or alpha-CROWN (verify/bounds.h);
//   a = clip(tanh(mu))     the mode (tanh with a squashed policy), clipped to the action box as
//                          the env does;
//   a' = CBF(s, a)         with a CBF shield: the filter of shields/cbf.h for barriers whose rows
//                          each constrain one action entry (cartpole-safe, point-circle). With
//                          such rows the feasible set is a box [L(s), U(s)] per entry and the
//                          exact projection is a' = min(max(a, L), U), monotone in a, L and U, so
//                          its bounds come from those of a, L and U (the Lie derivatives by
//                          interval forward-mode AD of the model). A state of the box where some
//                          [L, U] may be empty takes the slack programme, whose result is only
//                          known to lie in the action box: then a' is the whole box. Rows that
//                          couple entries make the whole box too (sound, loose).
//   u = u0 + scale a'      the model input.
// Tubes also use the controller's linear form in the state (Slope, without a CBF), which keeps
// the feedback's correlation that the input box alone loses (verify/reach.h).
// The network bounds hold for the network in exact arithmetic on its float weights; the float
// network differs by its rounding, which these bounds do not enclose: a' is widened by
// `float_margin` (1 + |a'|) (1e-4 by default, far above the 1e-6 relative deviation sampled at
// the policies of paper/verify.md) - a margin, not a proof, stated beside every result.
//
// Complete checking (eq. 33; as in branch-and-bound verifiers, Bunel et al. 2018, "A unified
// view of piecewise linear neural network verification", NeurIPS): a queue of boxes, first the
// initial box cut into `splits` parts per dimension. Each box's tube (verify/reach.h) either
// stays in the safe set (the box is verified) or not; then the model is simulated from the box's
// centre and from random points of it under the concrete controller (the same pipeline on a
// point, RK4 with 20 substeps per control step), and a sample that leaves the safe set is
// certified by the tube from that single state: when the enclosure at some step lies wholly
// outside the safe set, the model's trajectory from that state provably leaves it, and the
// property is falsified with that counterexample. Otherwise the box is bisected along its widest
// dimension relative to the initial box's, both halves queued. A time or box budget that runs
// out leaves "unknown" with the verified fraction of the initial box's volume.
#ifndef TAILSAFE_VERIFY_CLOSED_LOOP_H_
#define TAILSAFE_VERIFY_CLOSED_LOOP_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "verify/bounds.h"
#include "verify/reach.h"

namespace tailsafe::verify {

// The CBF shield's constants (shields/cbf.h): barriers already moved inwards by the margin.
struct CbfAbstraction {
  std::vector<envs::SafetyDescription::Barrier> barriers;
  double k1 = 1, k2 = 2;
};

struct PolicyAbstraction {
  // A box holding the observation of every state of a box (envs::Env::ObservationBox).
  std::function<bool(const core::Interval* state, core::Interval* obs)> observe;
  int obs_dim = 0;
  bool observation_is_state = false;  // o = s up to float rounding (for the mean-value form)
  // The normaliser's float constants: x = clip((o - mean) * inv_std, -clip, clip); empty: none.
  Eigen::VectorXd obs_mean, obs_inv_std;
  double obs_clip = 10;
  bool squash = false;                        // a = tanh(mu)
  Eigen::VectorXd act_low, act_high;          // the env's action box
  Eigen::VectorXd input_offset, input_scale;  // u = offset + scale .* a
  std::optional<CbfAbstraction> cbf;
  BoundMethod method = BoundMethod::kCrown;
  AlphaOptions alpha;
  double float_margin = 1e-4;
};

class PolicyController {
 public:
  // kInvalidArgument when the sizes do not fit the model and the network.
  static core::Result<PolicyController> Make(const envs::ControlAffineModel& model,
                                             PolicyAbstraction spec, Network net);
  // The env actions (after the shield) for every state of the box.
  core::Result<IntervalBox> ActionBox(const IntervalBox& states) const;
  // The model inputs u = offset + scale a.
  core::Result<IntervalBox> InputBox(const IntervalBox& states) const;
  // The same pipeline at one state: the midpoint of the point box's input enclosure.
  Eigen::VectorXd Input(const Eigen::VectorXd& state) const;
  InputBounds AsInputBounds() const;
  // The controller's linear form u(s) in u_mid + J (s - m) + extra over the box (verify/reach.h):
  // CROWN's linear bounds A_l x + b_l <= z(x) <= A_u x + b_u of the mean head (its output
  // activation relaxed too) give z in K x + R, K = (A_l + A_u) / 2, R the remainder over the box;
  // x = (s - mean) inv_std; the squash and the clip g by their slope range G over z's bounds,
  // g(z) in g(z_c) + G (z - z_c); u = offset + scale g. For the pipeline in exact arithmetic
  // (the observation's and the normaliser's float rounding are below 1e-7 relative); extra is
  // the float margin. False with a CBF (its clamp's bounds depend on the state too), an
  // observation that is not the state, or the normaliser's clip active on the box.
  bool Slope(const IntervalBox& states, ControllerSlope* out) const;
  InputSlope AsInputSlope() const;
  // The CBF stage alone: a (the env actions proposed over the box, in place) becomes the box of
  // the filter's actions (nothing without a CBF).
  void FilterBox(const IntervalBox& states, IntervalBox* a) const;
  const Network& network() const { return net_; }
  const PolicyAbstraction& spec() const { return spec_; }

 private:
  PolicyController(const envs::ControlAffineModel& model, PolicyAbstraction spec, Network net);
  core::Result<IntervalBox> Actions(const IntervalBox& states, BoundMethod method,
                                    double margin) const;
  core::Result<IntervalBox> Inputs(core::Result<IntervalBox> actions) const;
  const envs::ControlAffineModel* model_;
  PolicyAbstraction spec_;
  Network net_;
  // net_ with an identity layer after a nonlinear output activation, so that CROWN's linear
  // bounds of its last pre-activation relax that activation too (Slope).
  Network net_out_;
};

struct CheckOptions {
  int horizon = 50;
  double dt = 0.02;  // control period
  int splits = 1;    // initial parts per dimension
  int substeps = 4;  // enclosures per control step (verify/reach.h ReachTube)
  int max_boxes = 20000;
  double time_budget_s = 60;
  int falsify_samples = 4;  // random points per box besides its centre
  std::uint64_t seed = 1;
  // Called about every progress_every_s seconds of branch and bound: tubes so far, the verified
  // fraction so far and the boxes queued.
  std::function<void(int boxes, double verified_fraction, int queued)> progress;
  double progress_every_s = 2;
};

struct Counterexample {
  Eigen::VectorXd x0;
  std::vector<Eigen::VectorXd> states;  // the RK4 model trajectory at the control steps
  int certified_step = -1;              // the step whose enclosure lies wholly outside the safe set
};

struct CheckResult {
  enum class Outcome { kVerified, kFalsified, kUnknown };
  Outcome outcome = Outcome::kUnknown;
  std::vector<IntervalBox> verified, open;  // verified boxes; boxes left when the budget ran out
  double verified_fraction = 0;             // of the initial box's volume
  int boxes = 0;                            // tubes computed
  double seconds = 0;
  Tube tube;           // the hull of the tubes of the initial parts
  Tube verified_tube;  // the hull of the verified boxes' tubes (inside the safe set)
  std::optional<Counterexample> counterexample;
};
const char* OutcomeName(CheckResult::Outcome o);

// Classic RK4 of the model from s with the input u held over dt, in `substeps` steps, in place.
void IntegrateModel(const envs::ControlAffineModel& model, Eigen::VectorXd& s,
                    const Eigen::VectorXd& u, double dt, int substeps);

// The model trajectory from x0 under the concrete controller, RK4 with `substeps` per control
// step; the first control step at whose end or inside which a barrier is crossed (-1: none).
struct Simulation {
  std::vector<Eigen::VectorXd> states;
  int unsafe_step = -1;
};
Simulation SimulateModel(const envs::ControlAffineModel& model, const PolicyController& policy,
                         const Eigen::VectorXd& x0, int horizon, double dt,
                         const envs::SafetyDescription* safety, int substeps = 20);

// kInvalidArgument for a bad box (wrong size, lo > hi, not finite) or options; errors of the
// enclosures pass through.
core::Result<CheckResult> CheckSafety(const envs::ControlAffineModel& model,
                                      const PolicyController& policy,
                                      const envs::SafetyDescription& safety, const IntervalBox& x0,
                                      const CheckOptions& options);

}  // namespace tailsafe::verify

#endif  // TAILSAFE_VERIFY_CLOSED_LOOP_H_
