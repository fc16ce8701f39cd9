// The subcommands of `tailsafe` over the runner library: each parses its argv with
// Boost.ProgramOptions, calls the runner and prints the result. Bad input raises UsageError.
#ifndef TAILSAFE_EXPERIMENTS_CLI_COMMANDS_H_
#define TAILSAFE_EXPERIMENTS_CLI_COMMANDS_H_

#include <string>
#include <vector>

namespace tailsafe::experiments {

int TrainCommand(const std::vector<std::string>& args);
int EvalCommand(const std::vector<std::string>& args);
int SweepCommand(const std::vector<std::string>& args);
int TableCommand(const std::vector<std::string>& args);
int PlotCommand(const std::vector<std::string>& args);
int ParetoCommand(const std::vector<std::string>& args);
int DemosCommand(const std::vector<std::string>& args);
int IrlCommand(const std::vector<std::string>& args);
int VerifyCommand(const std::vector<std::string>& args);
int RenderCommand(const std::vector<std::string>& args);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_CLI_COMMANDS_H_
