// Option parsing shared by the subcommands (Boost.ProgramOptions stays inside experiments/).
#ifndef TAILSAFE_EXPERIMENTS_COMMAND_H_
#define TAILSAFE_EXPERIMENTS_COMMAND_H_

#include <boost/program_options.hpp>
#include <string>
#include <vector>

namespace tailsafe::experiments {

// Parses `tailsafe <command> args`; unknown options and bad values become one UsageError line
// naming the command.
boost::program_options::variables_map ParseCommand(
    const std::string& command, const boost::program_options::options_description& desc,
    const std::vector<std::string>& args,
    const boost::program_options::positional_options_description* positional = nullptr);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_COMMAND_H_
