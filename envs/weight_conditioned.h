// A task whose observation carries the scalarisation weights of its reward channels, for
// weight-conditioned multi-objective learners (one policy for every w on the simplex; Abels et
// al. 2019, "Dynamic weights in multi-objective deep RL", condition the Q-network on w the same
// way; Yang et al. 2019's envelope Q-learning too).
//
// The observation is the task's followed by w (num_rewards entries, w_i >= 0, sum w_i = 1); the
// scalar reward is w . r (the channels pass through unchanged). Without fixed weights a fresh w
// is drawn at every Reset, uniformly on the simplex (Dirichlet(1, ..., 1): normalised
// exponentials, Devroye 1986, ch. XI.4), from the wrapper's own stream; with fixed weights (an
// evaluation at one point of the front) w stays put. The wrapped task is re-seeded from that
// stream at every Reset, so the episode is a function of the wrapper's stream and actions and
// Env::SaveState / LoadState replay it exactly. The wrapper has no analytic model and no safety
// description: shields do not apply to it.
#ifndef TAILSAFE_ENVS_WEIGHT_CONDITIONED_H_
#define TAILSAFE_ENVS_WEIGHT_CONDITIONED_H_

#include <memory>
#include <vector>

#include "envs/env.h"

namespace tailsafe::envs {

class WeightConditioned final : public Env {
 public:
  // The task must have at least two reward channels; fixed_weights empty (draw per episode) or
  // num_rewards entries on the simplex (checked by the caller: CHECK here).
  WeightConditioned(std::unique_ptr<Env> task, std::vector<double> fixed_weights);
  // The weights of the last step (those its reward was scalarised with), valid after a Step even
  // when that step ended the episode and a Reset drew new ones.
  const core::Vector<float>& step_weights() const { return step_weights_; }
  const core::Vector<float>& weights() const { return weights_; }
  const Env& task() const { return *task_; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  std::unique_ptr<Env> task_;
  std::vector<double> fixed_;
  core::Vector<float> weights_, step_weights_, obs_;
  StepOutput task_out_;
};

// Draws w uniformly on the simplex of dimension w.size() (Dirichlet(1)).
void SampleSimplex(core::Rng& rng, core::VectorRef<float> w);

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_WEIGHT_CONDITIONED_H_
