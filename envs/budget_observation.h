// A task whose observation carries the spent cost budget: the task's observation followed by
// C_<t,k / d for every cost channel k, the cost the episode has paid before this step in units
// of the limit d. The static CVaR of the episode cost is not optimised by a policy of the state
// alone; its optimum is Markov in the state augmented with the accumulated cost (Bauerle & Ott
// 2011, "Markov decision processes with average-value-at-risk criteria"; Chow, Ghavamzadeh,
// Janson & Pavone 2018, JMLR, whose CVaR policies act on (x, s) with s the remaining budget), so
// dppo-lag's policy and critics see it (env.budget_observation). The wrapped task is re-seeded
// from the wrapper's stream at every Reset, so the episode is a function of that stream and the
// actions and Env::SaveState / LoadState replay it exactly. The model, safety description and
// drawing are the task's (shields see through it); the observation is no function of the model
// state, so verification does not apply (ObservationBox is false).
#ifndef TAILSAFE_ENVS_BUDGET_OBSERVATION_H_
#define TAILSAFE_ENVS_BUDGET_OBSERVATION_H_

#include <memory>

#include "envs/env.h"

namespace tailsafe::envs {

class BudgetObservation final : public TaskWrapper {
 public:
  // limit: d > 0, the per-episode cost limit the budget is counted in.
  BudgetObservation(std::unique_ptr<Env> task, double limit);
  bool ObservationBox(const core::Interval*, core::Interval*) const override { return false; }
  const core::Vector<double>& spent() const { return spent_; }  // (K) C_<t,k of the episode

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void Observe(core::VectorRef<float> obs) const;  // task_obs_ and spent_ / d
  double limit_;
  core::Vector<double> spent_;  // (K) cost paid so far in the episode
  core::Vector<float> task_obs_;
  StepOutput task_out_;
};

// The task's spec with K more observation entries (the spent budget per channel).
EnvSpec BudgetSpec(const EnvSpec& task);

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_BUDGET_OBSERVATION_H_
