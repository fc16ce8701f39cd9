// One control step of a task's analytic model s_dot = f(s) + g(s) u (envs::ControlAffineModel)
// enclosed soundly for a box of states and a box of constant inputs (report eq. 34-35): the
// building block of closed-loop reachability.
//
// Method (first-order interval Taylor with an a-priori enclosure; Nedialkov, Jackson & Corliss
// 1999, "Validated solutions of initial value problems for ordinary differential equations",
// Appl. Math. Comput. 105, sec. 3): with F(E) = f(E) + g(E) U the models' interval extension,
// a box E with X + [0, h] F(E) inside E holds every solution from X over [0, h] (Picard-Lindelof:
// the Picard operator maps the functions with values in E into themselves). It is found by
// iterating E <- X + [0, h] F(E) from E = X, widened by 10% and 1e-9 each time, until it
// contains its image (at most 50 tries; a step too long for that fails). By the mean value
// theorem for integrals s(h) = s(0) + int_0^h F(s(t)) dt lies in X + h F(E). For models with
// derivative extensions (ControlAffineModel::DriftDual) the centred (mean-value) form is
// intersected with it: s(h; z) in s(h; m) + Y (Z - m) over z = (s0, u) in X x U with midpoint m,
// the midpoint's step enclosed as above and Y the flow's Jacobian, enclosed through the
// variational equation Y' = F_s Y + [0, F_u], Y(0) = [I, 0], by the same a-priori argument with
// F_s, F_u over E (forward-mode AD over intervals, core::IntervalDual); the midpoint's own step
// is also taken to second order (s(h) in m + h F(m) + h^2 / 2 (F_s F)(E_m), the Lagrange
// remainder), O(h^3) wide. The centred form follows a contracting linear part, which the
// first-order form alone widens. Every operation is
// core::Interval's, so the enclosure is sound in floating point for the model as written in
// double. The model is the task's analytic model, not the ODE simulation: the simulation's
// deviation from it is measured separately.
#ifndef TAILSAFE_VERIFY_REACH_H_
#define TAILSAFE_VERIFY_REACH_H_

#include <functional>
#include <vector>

#include "core/interval.h"
#include "core/status.h"
#include "envs/env.h"

namespace tailsafe::verify {

using IntervalBox = std::vector<core::Interval>;

struct StepEnclosure {
  IntervalBox next;      // the states at t = h
  IntervalBox a_priori;  // the states over [0, h]
  int iterations = 0;
};

// kInvalidArgument for a model without interval extensions or sizes that do not fit;
// kNumericalError when no a-priori enclosure is found (ReachTube cuts its tube there instead).
core::Result<StepEnclosure> EncloseStep(const envs::ControlAffineModel& model,
                                        const IntervalBox& states, const IntervalBox& inputs,
                                        double h);

// The controller in the loop: a box of inputs (model units) holding the input for every state of
// the box, e.g. a policy's output bounds (verify/bounds.h) through its normaliser and action map.
using InputBounds = std::function<core::Result<IntervalBox>(const IntervalBox& states)>;

// The range of a barrier's n's over a box (interval arithmetic): the barrier holds on the whole
// box when its hi is at most b, fails on the whole box when its lo exceeds b.
core::Interval BarrierRange(const envs::SafetyDescription::Barrier& barrier,
                            const IntervalBox& box);

// The safe set: SafetyDescription's linear barriers n_i's <= b_i and, where the model has one
// (envs::ControlAffineModel::BarrierBox), its nonlinear barrier h(s) >= 0.
enum class SafeSetVerdict { kInside, kOutside, kUndecided };
// kInside: every state of the box is safe; kOutside: none is; else kUndecided.
SafeSetVerdict ClassifyBox(const envs::ControlAffineModel& model,
                           const envs::SafetyDescription& safety, const IntervalBox& box);

// The box cut into `splits` equal parts along every dimension of positive width (splits^d boxes).
std::vector<IntervalBox> SplitBox(const IntervalBox& x, int splits);

// The controller's mean-value form over a box of states with midpoint m: u(s) in u_mid + J (s - m)
// + extra for every s of the box (J: act_dim x state_dim, row-major). It lets the tube keep the
// feedback's correlation between state and input, which the input box alone loses.
struct ControllerSlope {
  IntervalBox u_mid, extra;
  std::vector<core::Interval> jacobian;
};
using InputSlope = std::function<bool(const IntervalBox& states, ControllerSlope* out)>;

// The closed loop's reachable tube from x0 over `horizon` control steps of length h, the input
// held over each step (zero-order hold, as the tasks apply actions): the initial box split into
// `splits` equal parts along every dimension, each part propagated step by step (EncloseStep with
// the controller's input box for the part's current box), the tube the hull of the parts.
// (Dimensions of zero width are not split.)
// Safety (ClassifyBox: the linear barriers and the model's BarrierBox) is checked on the
// a-priori boxes, so
// between the sample times too; a box that may cross a barrier makes the tube unsafe from that
// step on (it is still propagated). With `substeps` > 1 each control step is enclosed as that
// many steps of h / substeps under the same input box, and the box over the step is the hull of
// theirs: the a-priori box of a whole step overshoots the motion by about h times the speed's
// spread, which decides safety near the boundary. With `slope`, each step's end box is also
// intersected with the closed loop's centred form s(h; m, u_c) + (Y_s + Y_u J)(X - m) + Y_u (...)
// (reach.cpp ClosedLoopStep). The boxes still wrap (a rotated set is enclosed
// by its axis-aligned box at every step), which splitting reduces.
struct Tube {
  std::vector<IntervalBox> states;   // at t = k h, k = 0 .. horizon
  std::vector<IntervalBox> between;  // over [k h, (k + 1) h], k < horizon
  bool safe = true;
  int first_unsafe_step = -1;  // the first k whose step may leave the safe set
  // Steps enclosed: the horizon, or the step at which a part's set grew too wide for an
  // enclosure or for the controller's bounds (an observation outside its chart, kNumerical from
  // the controller): the tube is cut there and not safe.
  int valid_steps = 0;
};

core::Result<Tube> ReachTube(const envs::ControlAffineModel& model, const InputBounds& controller,
                             const IntervalBox& x0, int horizon, double h,
                             const envs::SafetyDescription* safety, int splits = 1,
                             int substeps = 1, const InputSlope* slope = nullptr);

}  // namespace tailsafe::verify

#endif  // TAILSAFE_VERIFY_REACH_H_
