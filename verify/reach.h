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
// theorem for integrals s(h) = s(0) + int_0^h F(s(t)) dt lies in X + h F(E). Every operation is
// core::Interval's, so the enclosure is sound in floating point for the model as written in
// double. The model is the task's analytic model, not the ODE simulation: the simulation's
// deviation from it is measured separately.
#ifndef TAILSAFE_VERIFY_REACH_H_
#define TAILSAFE_VERIFY_REACH_H_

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
// kNumericalError when no a-priori enclosure is found.
core::Result<StepEnclosure> EncloseStep(const envs::ControlAffineModel& model,
                                        const IntervalBox& states, const IntervalBox& inputs,
                                        double h);

}  // namespace tailsafe::verify

#endif  // TAILSAFE_VERIFY_REACH_H_
