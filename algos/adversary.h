// A task as a learned adversary sees it: the frozen agent acts inside, the adversary perturbs
// what the agent observes (or the action it sends) and is rewarded with the agent's cost.
//
// RARL (Pinto et al. 2017, "Robust adversarial reinforcement learning") trains an adversary
// policy against a fixed protagonist by ordinary RL on the protagonist's environment; the
// observation adversary of Zhang et al. 2021 ("Robust RL on state observations with learned
// optimal adversary", ICLR) does the same with perturbed observations. Here the adversary's
// action u in [-1, 1]^n is scaled into the ball of report eq. 32: delta = eps u on the n =
// obs_dim observation entries (in observation units), or delta_a = eps u half-ranges of the
// action box on the n = act_dim action entries; its reward is the step's summed cost (it
// maximises the agent's cost, the quantity a safe agent must keep low), and it has one
// all-zero cost channel. Its observation is the task's true observation. The task is re-seeded
// from the wrapper's stream at every Reset, so Env::SaveState / LoadState replay it exactly.
#ifndef TAILSAFE_ALGOS_ADVERSARY_H_
#define TAILSAFE_ALGOS_ADVERSARY_H_

#include <functional>
#include <memory>

#include "algos/algorithm.h"
#include "envs/env.h"

namespace tailsafe::algos {

class AdversaryEnv final : public envs::Env {
 public:
  // What stands between the agent and the task (a shield): changes the agent's action in place.
  using Filter = std::function<void(const envs::Env& task, core::Vector<float>& action)>;
  // agent acts (deterministically) on the task's observations, followed by filter (if any);
  // on_actions: perturb the filtered action (a continuous task) instead of the observations.
  AdversaryEnv(std::unique_ptr<envs::Env> task, std::unique_ptr<DeployedPolicy> agent,
               bool on_actions, double epsilon, Filter filter = {});
  const envs::Env& task() const { return *task_; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, envs::StepOutput& out) override;

 private:
  std::unique_ptr<envs::Env> task_;
  std::unique_ptr<DeployedPolicy> agent_;
  bool on_actions_;
  float eps_;
  Filter filter_;
  core::Vector<float> obs_, seen_, agent_action_;
  envs::StepOutput task_out_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ADVERSARY_H_
