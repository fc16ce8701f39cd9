// Name -> factory registries (only experiments/ sees them). Factories read their options from
// the Config ("env.*" keys) and report bad values as UsageError naming the key.
#ifndef TAILSAFE_EXPERIMENTS_REGISTRY_H_
#define TAILSAFE_EXPERIMENTS_REGISTRY_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "algos/algorithm.h"
#include "envs/env.h"
#include "experiments/runner/config.h"
#include "experiments/runner/options.h"

namespace tailsafe::experiments {

struct EnvEntry {
  std::string name;
  std::string summary;  // one line for `tailsafe list envs`
  std::unique_ptr<envs::Env> (*make)(Config& config);
  std::vector<OptionDoc> (*options)();  // its env.* keys with defaults and docs
};

const std::vector<EnvEntry>& EnvRegistry();
// Throws UsageError naming the unknown env and the known ones.
std::unique_ptr<envs::Env> MakeEnv(const std::string& name, Config& config);
// With the task's default options.
std::unique_ptr<envs::Env> MakeEnv(const std::string& name);

// An algorithm's options, read and validated from a Config: everything needed to build its
// trainer for a task and to load its policy from a checkpoint of that trainer.
class AlgoSetup {
 public:
  virtual ~AlgoSetup() = default;
  virtual int num_envs() const = 0;          // training envs (train.num_envs)
  virtual double cost_limit() const = 0;     // train.cost_limit
  virtual bool samples_actions() const = 0;  // has a sampled policy for eval.stochastic
  // Whether the algorithm can run on the task (e.g. SAC needs a continuous action box).
  virtual core::Status CheckEnv(const envs::EnvSpec& spec) const = 0;
  virtual std::unique_ptr<algos::Algorithm> MakeTrainer(
      std::vector<std::unique_ptr<envs::Env>> envs, std::uint64_t seed) const = 0;
  // An empty policy of the trained architecture; DeployedPolicy::Load fills it.
  virtual std::unique_ptr<algos::DeployedPolicy> MakePolicy(const envs::EnvSpec& spec) const = 0;
  // The env the learner and its deployed policy see, built around the task (checked by CheckEnv
  // first): the task itself, or for weight-conditioned learners the task with its weights in the
  // observation, drawn per episode (training) or fixed at the evaluation weights.
  virtual std::unique_ptr<envs::Env> WrapEnv(std::unique_ptr<envs::Env> task,
                                             bool /*training*/) const {
    return task;
  }
  // Weight-conditioned learners: the task fixed at weights w, and the weights of the front a
  // finished run is evaluated at (front.json; empty: no front).
  virtual std::unique_ptr<envs::Env> WrapEnvAt(std::unique_ptr<envs::Env> task,
                                               const std::vector<double>& /*w*/) const {
    return task;
  }
  virtual std::vector<std::vector<double>> FrontWeights(int /*num_rewards*/) const { return {}; }
};

struct AlgoEntry {
  std::string name;
  std::string summary;  // one line for `tailsafe list algos`
  // Reads the algorithm's keys (algo.*, lagrange.*, pid.*, cpo.*, risk.*, train.num_envs,
  // train.threads, train.cost_limit); throws UsageError naming a bad key.
  std::unique_ptr<AlgoSetup> (*read)(Config& config, const std::string& name);
};
const std::vector<AlgoEntry>& AlgoRegistry();
// The options declared once (Fields()), in groups for `tailsafe list options`: each task's env.*
// keys, then the keys of each lagrange.method.
std::vector<std::pair<std::string, std::vector<OptionDoc>>> OptionGroups();

// A task's recommended setting for a family of learners (as RL Baselines3 Zoo's per-env
// hyperparameter files): applied unless the user gives the key (Config::Recommend), written to
// config.ini with why, listed by `tailsafe list options --env TASK`.
struct TaskSetting {
  std::string env;     // the task
  std::string family;  // "on-policy" (ppo, ppo-lag, ppo-pid, cpo, dppo-lag, mo-ppo-lag),
                       // "off-policy" (sac-lag, wcsac), "every" or one algorithm's name
  std::string key, value;
  std::string why;  // one line: the measurement behind it
};
const std::vector<TaskSetting>& TaskSettings();
// Whether a setting of `family` applies to the algorithm `algo`.
bool InFamily(const std::string& family, const std::string& algo);
// Recommends the task's settings for the algorithm into config (both given as train.env,
// train.algo); unknown names are left to MakeEnv / ReadAlgo to report.
void ApplyTaskSettings(const std::string& env, const std::string& algo, Config& config);

// Throws UsageError naming the unknown algorithm and the known ones.
std::unique_ptr<AlgoSetup> ReadAlgo(const std::string& name, Config& config);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_REGISTRY_H_
