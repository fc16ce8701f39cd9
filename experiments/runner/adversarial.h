// A learned adversary built from a run's options (algos/adversary.h): PPO with its default
// options on AdversaryEnv copies of the task, each holding a copy of the agent behind the run's
// shield (shield.name). `tailsafe eval --attack learned` trains one against a checkpoint;
// adversarial training (robust.adversary) trains one against the live agent between its epochs.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_ADVERSARIAL_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_ADVERSARIAL_H_

#include <memory>
#include <string>
#include <vector>

#include "algos/adversary.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/shielding.h"

namespace tailsafe::experiments {

class LearnedAdversary {
 public:
  // agent: the run's algorithm (its policy architecture and env wrapping); training: the task as
  // the learner sees it in training (AlgoSetup::WrapEnv). Throws UsageError for bad shields.
  LearnedAdversary(const AlgoSetup& agent, const std::string& env_name, Config config,
                   bool training, bool on_actions, double epsilon, std::uint64_t seed);
  // Fills every agent copy from a checkpoint file (UsageError naming it) or a live trainer.
  void LoadAgents(const std::string& checkpoint);
  void CopyAgents(const std::vector<core::TensorRef>& from);
  // Trains the adversary until total_steps env steps in all (cumulative); throws when its
  // training diverged.
  void Train(long long total_steps);
  // An empty adversary policy (for PerturbedEnv), and its parameters copied from the trainer.
  std::unique_ptr<algos::DeployedPolicy> MakePolicy() const;
  void CopyPolicyTo(algos::DeployedPolicy& policy);
  // The deterministic perturbation direction u(obs), clipped to [-1, 1].
  const core::Vector<float>& Act(const core::Vector<float>& obs);
  // The adversary's last mean episode return: the agent's episode cost under attack.
  double last_cost() const { return trainer_->summary().last_return_mean; }

 private:
  std::unique_ptr<AlgoSetup> ppo_;
  envs::EnvSpec spec_;
  std::vector<ShieldSlot> shields_;
  std::vector<algos::AdversaryEnv*> envs_;
  std::unique_ptr<algos::Algorithm> trainer_;
  core::Vector<float> u_;
};

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_ADVERSARIAL_H_
