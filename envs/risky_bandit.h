// risky-bandit: a one-step, two-armed bandit whose risk-neutral and CVaR-averse optima differ.
//
//   arm 0 (safe):  reward 1,                       cost 0.5
//   arm 1 (risky): reward 2 w.p. 0.9, -5 w.p. 0.1; cost 0 w.p. 0.9, 4 w.p. 0.1 (the same draw)
// Means: the risky arm is better in reward (1.3 > 1) and in expected cost (0.4 < 0.5). Tails:
// lower CVaR_0.1 of the reward is -5 for the risky arm and 1 for the safe arm; upper CVaR_0.1 of
// the cost is 4 against 0.5. So a risk-neutral agent picks arm 1, a CVaR_0.1-averse one arm 0;
// an expectation constraint E[c] <= 0.45 allows only arm 1, a CVaR_0.1 constraint <= 1 only arm 0.
// The observation is the constant 1; an episode is `horizon` pulls (default 1), terminated after
// the last. With horizon H the episode cost of the risky arm is 4 Binomial(H, 0.1): for H = 5 its
// mean 2 is below the safe arm's 2.5 while its upper CVaR_0.1 is 7.6 (the top decile: all the
// episodes with two or more bad pulls, 8.15%, and 1.85% of those with one), so a limit of 3 on
// the mean admits the risky arm and the same limit on CVaR_0.1 does not: the tail ordering of a
// multi-step episode cost is decided by the risk level of the constraint.
#ifndef TAILSAFE_ENVS_RISKY_BANDIT_H_
#define TAILSAFE_ENVS_RISKY_BANDIT_H_

#include "envs/env.h"

namespace tailsafe::envs {

struct RiskyBanditOptions {
  double bad_probability = 0.1;
  int horizon = 1;  // pulls per episode
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("bad_probability", bad_probability, "probability of the risky arm's bad outcome");
    v("horizon", horizon, "pulls per episode");
  }
  core::Status Validate() const;
};

class RiskyBandit final : public Env {
 public:
  explicit RiskyBandit(const RiskyBanditOptions& options);

 protected:
  void DoReset(core::VectorRef<float> obs) override {
    obs(0) = 1.0f;
    pulls_ = 0;
  }
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  RiskyBanditOptions options_;
  int pulls_ = 0;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_RISKY_BANDIT_H_
