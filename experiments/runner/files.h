// Files of run and sweep directories: atomic writes and JSON documents (nlohmann/json; the
// header stays in the .cpp files, callers see text or typed values).
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_FILES_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_FILES_H_

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace tailsafe::experiments {

// Writes text to a temporary file and renames it, so no partial file carries the real name.
void WriteFileAtomically(const std::filesystem::path& path, const std::string& text);

// The whole file; throws UsageError naming it when it cannot be read.
std::string ReadFile(const std::filesystem::path& path);

// The numeric top-level members of a JSON object file (summary.json, eval.json): arrays,
// objects and strings are skipped, null becomes NaN. Throws UsageError naming the file when it
// is not a JSON object.
std::map<std::string, double> ReadJsonNumbers(const std::filesystem::path& path);

// One point of a weight-conditioned run's front.json: the weights and the evaluation's numbers.
struct FrontPoint {
  std::vector<double> weights;
  std::map<std::string, double> metrics;
};
// front.json: {"reward_names": [...], "points": [{"weights": [...], <metrics>}, ...]}. Throws
// UsageError naming the file when it is malformed (no points, weights not numbers of the
// reward channels' count).
std::vector<FrontPoint> ReadFront(const std::filesystem::path& path);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_FILES_H_
