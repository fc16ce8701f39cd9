// Shields in front of the envs of a run: one slot per env (the shield, its statistics and
// scratch), built from the shield.* keys, and the timed filter that records every outcome.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_SHIELDING_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_SHIELDING_H_

#include <memory>
#include <string>
#include <vector>

#include "algos/evaluate.h"
#include "envs/env.h"
#include "experiments/runner/config.h"
#include "shields/shield.h"

namespace tailsafe::experiments {

// shield.* keys (shields/shield.h); shield.name = none turns the shield off. Throws UsageError.
shields::ShieldOptions ReadShieldOptions(Config& c);

// One shield in front of one env, its statistics and scratch.
struct ShieldSlot {
  std::unique_ptr<shields::Shield> shield;
  std::unique_ptr<envs::Env> explore;  // data for learned shields
  shields::ShieldStats stats;
  core::Vector<float> proposed;
};

// One slot per env (none for name "none"); env_name and config build the learned shields'
// exploration envs. Throws UsageError naming shield.name.
std::vector<ShieldSlot> MakeShields(const std::string& name,
                                    const std::vector<const envs::Env*>& envs,
                                    const shields::ShieldOptions& options,
                                    const std::string& env_name, Config& config);

// The shield's action in place of `action`, timed and counted.
core::Status FilterTimed(ShieldSlot& slot, const envs::Env& env, core::VectorRef<float> action);

// act followed by the shield (when there is one).
algos::ActionFn Shielded(algos::ActionFn act, ShieldSlot* slot, const envs::Env& env);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_SHIELDING_H_
