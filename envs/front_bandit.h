// front-bandit: a one-step, two-objective bandit whose Pareto front is known in closed form, for
// multi-objective learners and Pareto tools (report section 1.14.2).
//
// The action a in [-1, 1] sets theta = (a + 1) / 2 in [0, 1] and pays the two reward channels
//   r1 = cos(pi theta / 2)^(2/p),  r2 = sin(pi theta / 2)^(2/p),   so r1^p + r2^p = 1:
// every action is Pareto-optimal and the front is the superellipse of exponent p
// (env.front_shape): p = 2 the quarter circle (every point supported by a linear scalarisation
// w1 r1 + w2 r2), p = 1 the segment r1 + r2 = 1, p < 1 a front bulging towards the origin, where
// linear scalarisation finds only the two ends. Its hypervolume against (0, 0) is the area
// under the curve, Gamma(1 + 1/p)^2 / Gamma(1 + 2/p) (pi / 4, 1 / 2, 1 / 6 for p = 2, 1, 1/2).
// For p > 1 the linear scalarisation w1 r1 + w2 r2 is maximised at tan(pi theta / 2) =
// (w2 / w1)^(1 / (2 - 2/p)) (setting its derivative in theta to zero; p = 2: the point in the
// direction of w). The scalar reward is r1 + r2; the task has no
// cost (one channel, identically 0). Observation: the constant 1.
#ifndef TAILSAFE_ENVS_FRONT_BANDIT_H_
#define TAILSAFE_ENVS_FRONT_BANDIT_H_

#include "envs/env.h"

namespace tailsafe::envs {

struct FrontBanditOptions {
  double front_shape = 2;  // p > 0
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("front_shape", front_shape, "exponent p of the front r1^p + r2^p = 1 (2: quarter circle)");
  }
  core::Status Validate() const;
};

class FrontBandit final : public Env {
 public:
  explicit FrontBandit(const FrontBanditOptions& options);
  // The two rewards of action a (clipped to [-1, 1]).
  static void Rewards(double a, double p, double* r1, double* r2);

 protected:
  void DoReset(core::VectorRef<float> obs) override { obs(0) = 1.0f; }
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  FrontBanditOptions options_;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_FRONT_BANDIT_H_
