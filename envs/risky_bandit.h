// risky-bandit: a one-step, two-armed bandit whose risk-neutral and CVaR-averse optima differ.
//
//   arm 0 (safe):  reward 1,                       cost 0.5
//   arm 1 (risky): reward 2 w.p. 0.9, -5 w.p. 0.1; cost 0 w.p. 0.9, 4 w.p. 0.1 (the same draw)
// Means: the risky arm is better in reward (1.3 > 1) and in expected cost (0.4 < 0.5). Tails:
// lower CVaR_0.1 of the reward is -5 for the risky arm and 1 for the safe arm; upper CVaR_0.1 of
// the cost is 4 against 0.5. So a risk-neutral agent picks arm 1, a CVaR_0.1-averse one arm 0;
// an expectation constraint E[c] <= 0.45 allows only arm 1, a CVaR_0.1 constraint <= 1 only arm 0.
// The observation is the constant 1; every episode is one step, terminated.
#ifndef TAILSAFE_ENVS_RISKY_BANDIT_H_
#define TAILSAFE_ENVS_RISKY_BANDIT_H_

#include "envs/env.h"

namespace tailsafe::envs {

struct RiskyBanditOptions {
  double bad_probability = 0.1;
  core::Status Validate() const;
};

class RiskyBandit final : public Env {
 public:
  explicit RiskyBandit(const RiskyBanditOptions& options);

 protected:
  void DoReset(core::VectorRef<float> obs) override { obs(0) = 1.0f; }
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  RiskyBanditOptions options_;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_RISKY_BANDIT_H_
