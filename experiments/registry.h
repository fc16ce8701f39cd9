// Name -> factory registries (only experiments/ sees them). Factories read their options from
// the Config ("env.*" keys) and report bad values as UsageError naming the key.
#ifndef TAILSAFE_EXPERIMENTS_REGISTRY_H_
#define TAILSAFE_EXPERIMENTS_REGISTRY_H_

#include <memory>
#include <string>
#include <vector>

#include "envs/env.h"
#include "experiments/config.h"

namespace tailsafe::experiments {

struct EnvEntry {
  std::string name;
  std::string summary;  // one line for `tailsafe list envs`
  std::unique_ptr<envs::Env> (*make)(Config& config);
};

const std::vector<EnvEntry>& EnvRegistry();
// Throws UsageError naming the unknown env and the known ones.
std::unique_ptr<envs::Env> MakeEnv(const std::string& name, Config& config);
// With the task's default options.
std::unique_ptr<envs::Env> MakeEnv(const std::string& name);

struct AlgoEntry {
  std::string name;
  std::string summary;
};
const std::vector<AlgoEntry>& AlgoRegistry();

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_REGISTRY_H_
