// Demonstrations files (`tailsafe demos`, read by bc.demos): whole episodes of observations,
// actions, rewards and costs from a trained run or a built-in expert.
//
// The format is CSV with a header of `#` lines:
//   # tailsafe demonstrations v1
//   # env = cartpole-safe
//   # source = lqr                       (or the run directory)
//   # obs_dim = 4
//   # act_dim = 1
//   # num_actions = 0                    (> 0: discrete; action_0 is the index)
//   # num_costs = 1
//   episode,step,obs_0,...,action_0,...,reward,cost_0,...,terminated,truncated
//   0,0,0.0123,...
// one row per step: the observation the actor saw, the action the env received (after the
// shield), the reward and costs of that step, and whether it ended the episode. Numbers are
// written in their shortest exact form. Reading checks everything (the magic line, every key,
// the column names, the field count, finite numbers, episodes 0, 1, ... with steps 0, 1, ...,
// flags 0 or 1, discrete actions valid indices) and names the file and line of the first fault.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_DEMOS_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_DEMOS_H_

#include <filesystem>
#include <string>

#include "algos/imitation.h"
#include "experiments/runner/config.h"

namespace tailsafe::experiments {

void WriteDemonstrations(const std::filesystem::path& path, const algos::Demonstrations& d);
// Throws UsageError naming the file and line.
algos::Demonstrations ReadDemonstrations(const std::filesystem::path& path);

struct DemosRequest {
  std::string source;  // a run directory, or "lqr" (cartpole-safe, point-circle)
  std::string env;     // the task, for a built-in expert
  Config overrides;    // env.* (and shield.name) keys
  int episodes = 10;
  long long seed = 1;
  std::filesystem::path out;
};
struct DemosResult {
  algos::Demonstrations demos;
  double return_mean = 0, cost_mean = 0;
};
// Records the episodes and writes them to request.out. Throws UsageError for bad input.
DemosResult RecordDemonstrations(const DemosRequest& request);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_DEMOS_H_
