// A task whose observation carries what the episode has spent: the task's observation followed
// by C_<t,k / d for every cost channel k (the cost paid before this step in units of the limit
// d; env.budget_observation) and then by the time left (T - t) / T (env.time_observation).
// The static CVaR of the episode cost is not optimised by a policy of the state alone; its
// optimum is Markov in the state augmented with the accumulated cost (Bauerle & Ott 2011,
// "Markov decision processes with average-value-at-risk criteria"; Chow, Ghavamzadeh, Janson &
// Pavone 2018, JMLR, whose CVaR policies act on (x, s) with s the remaining budget), and on a
// time-limited task the optimal policy of any episode objective may depend on the time left
// (Pardo, Tavakoli, Levdik & Kormushev 2018, "Time limits in reinforcement learning"). The
// wrapped task is re-seeded from the wrapper's stream at every Reset, so the episode is a
// function of that stream and the actions and Env::SaveState / LoadState replay it exactly. The
// model, safety description and drawing are the task's (shields see through it); the extra
// entries are no function of the model state, so verification does not apply (ObservationBox is
// false).
#ifndef TAILSAFE_ENVS_AUGMENTED_OBSERVATION_H_
#define TAILSAFE_ENVS_AUGMENTED_OBSERVATION_H_

#include <memory>

#include "envs/env.h"

namespace tailsafe::envs {

struct AugmentOptions {
  double budget_limit = 0;  // d > 0: append C_<t,k / d per channel; 0: no budget entries
  bool time_left = false;   // append (T - t) / T (the task needs a time limit T)
};

class AugmentedObservation final : public TaskWrapper {
 public:
  AugmentedObservation(std::unique_ptr<Env> task, const AugmentOptions& options);
  bool ObservationBox(const core::Interval*, core::Interval*) const override { return false; }
  const core::Vector<double>& spent() const { return spent_; }  // (K) C_<t,k of the episode

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void Observe(core::VectorRef<float> obs) const;  // task_obs_, spent_ / d, time left
  AugmentOptions options_;
  core::Vector<double> spent_;  // (K) cost paid so far in the episode
  int steps_ = 0;               // steps taken in the episode
  core::Vector<float> task_obs_;
  StepOutput task_out_;
};

// The task's spec with the extra observation entries of `options`.
EnvSpec AugmentedSpec(const EnvSpec& task, const AugmentOptions& options);

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_AUGMENTED_OBSERVATION_H_
