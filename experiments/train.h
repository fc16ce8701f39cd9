// `tailsafe train` and `tailsafe eval`.
#ifndef TAILSAFE_EXPERIMENTS_TRAIN_H_
#define TAILSAFE_EXPERIMENTS_TRAIN_H_

#include <filesystem>
#include <string>
#include <vector>

namespace tailsafe::experiments {

// Writes text to a temporary file and renames it, so no partial file carries the real name.
void WriteFileAtomically(const std::filesystem::path& path, const std::string& text);

int TrainCommand(const std::vector<std::string>& args);
int EvalCommand(const std::vector<std::string>& args);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_TRAIN_H_
