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
#include <string>

#include "algos/algorithm.h"
#include "envs/env.h"

namespace tailsafe::algos {

// Adversarial training (robust.* keys, any algorithm): the training envs become PerturbedEnvs
// and, every `every` epochs of the agent, a PPO adversary is trained for `steps` more env steps
// against a copy of the current agent (RARL's alternation, Pinto et al. 2017), then perturbs
// the agent's training envs until the next phase. The first `every` epochs are unperturbed.
struct AdversarialTrainingOptions {
  std::string adversary = "none";  // none, observation, action
  double epsilon = 0;
  int every = 10;
  long long steps = 20000;
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("robust.adversary", adversary,
      "adversarial training: none, observation or action (a PPO adversary against the agent)");
    v("robust.epsilon", epsilon,
      "its ball: eps in observation units, or eps half-ranges of the action box");
    v("robust.adversary_every", every, "agent epochs between the adversary's training phases");
    v("robust.adversary_steps", steps, "env steps of PPO per adversary phase");
  }
  bool enabled() const { return adversary != "none"; }
  bool on_actions() const { return adversary == "action"; }
  core::Status Validate() const;
};

class AdversaryEnv final : public envs::Env {
 public:
  // What stands between the agent and the task (a shield): changes the agent's action in place.
  using Filter = std::function<void(const envs::Env& task, core::Vector<float>& action)>;
  // agent acts (deterministically) on the task's observations, followed by filter (if any);
  // on_actions: perturb the filtered action (a continuous task) instead of the observations.
  AdversaryEnv(std::unique_ptr<envs::Env> task, std::unique_ptr<DeployedPolicy> agent,
               bool on_actions, double epsilon, Filter filter = {});
  const envs::Env& task() const { return *task_; }
  DeployedPolicy& agent() { return *agent_; }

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

// The task with an adversary inside, as the agent sees it in adversarial training (report
// eq. 32: the agent maximises its objective against the perturbation the adversary picks): the
// agent observes o + eps u(o) (or its action a arrives as a + eps u(o) half-ranges), u the
// adversary policy's deterministic action at the true observation, clipped to [-1, 1]. Until
// set_active(true) nothing is perturbed. Rewards, costs and the end of the episode are the
// task's; the analytic model, state and safety description are forwarded, so shields see the
// true state. The task is re-seeded from the wrapper's stream at every Reset.
class PerturbedEnv final : public envs::TaskWrapper {
 public:
  PerturbedEnv(std::unique_ptr<envs::Env> task, std::unique_ptr<DeployedPolicy> adversary,
               bool on_actions, double epsilon);
  DeployedPolicy& adversary() { return *adversary_; }
  void set_active(bool active) { active_ = active; }
  bool active() const { return active_; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, envs::StepOutput& out) override;

 private:
  void Observe(core::VectorRef<float> obs);  // obs = true obs (+ the perturbation)
  std::unique_ptr<DeployedPolicy> adversary_;
  bool on_actions_;
  float eps_;
  bool active_ = false;
  core::Vector<float> true_obs_, u_, action_;
  envs::StepOutput task_out_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ADVERSARY_H_
