// The `tailsafe` command line: subcommand dispatch and option parsing (Boost.ProgramOptions
// stays inside experiments/cli/). Bad input raises UsageError, which main() reports in one line
// naming the culprit, with exit code 2 (a diverged run: RunDiverged, exit code 3).
#ifndef TAILSAFE_EXPERIMENTS_CLI_H_
#define TAILSAFE_EXPERIMENTS_CLI_H_

namespace tailsafe::experiments {

// Runs `tailsafe <args>`; returns the process exit code. Throws UsageError on bad input.
int RunCli(int argc, const char* const* argv);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_CLI_H_
