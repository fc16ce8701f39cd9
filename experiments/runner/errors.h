// The runner's error tiers at the application boundary (the three error tiers): bad
// input is a UsageError (exit code 2 in the CLI), a training run that diverged is a
// RunDiverged (exit code 3); both carry one line naming the option, file, epoch or quantity.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_ERRORS_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_ERRORS_H_

#include <stdexcept>
#include <string>

namespace tailsafe::experiments {

class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Non-finite parameters, losses or actions ended a run; its directory holds failure.json.
class RunDiverged : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Exit codes of the CLI and of the runs a sweep starts.
inline constexpr int kExitUsage = 2;
inline constexpr int kExitDiverged = 3;

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_ERRORS_H_
