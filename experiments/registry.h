// Name -> factory registries (only experiments/ sees them).
#ifndef TAILSAFE_EXPERIMENTS_REGISTRY_H_
#define TAILSAFE_EXPERIMENTS_REGISTRY_H_

#include <memory>
#include <string>
#include <vector>

#include "envs/env.h"

namespace tailsafe::experiments {

struct EnvEntry {
  std::string name;
  std::string summary;  // one line for `tailsafe list envs`
  std::unique_ptr<envs::Env> (*make)();  // with the task's default options
};

const std::vector<EnvEntry>& EnvRegistry();
// Throws UsageError naming the unknown env and the known ones.
std::unique_ptr<envs::Env> MakeEnv(const std::string& name);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_REGISTRY_H_
