// Options as flat dotted keys ("algo.lr", "env.cost_x_limit"), shared by INI files, --set
// overrides and sweeps. Every component reads its keys with a default; every read is recorded,
// so the resolved configuration (defaults included) can be written back as config.ini and rerun.
// A key that was given but never read is an error (a typo must not run silently differently);
// so is a number that does not parse or is not finite.
#ifndef TAILSAFE_EXPERIMENTS_CONFIG_H_
#define TAILSAFE_EXPERIMENTS_CONFIG_H_

#include <map>
#include <set>
#include <string>
#include <vector>

namespace tailsafe::experiments {

// The shortest text that reads back to exactly v (std::to_chars): 0.2 for 0.2.
std::string ShortestText(double v);

// Where a resolved value came from: the option's built-in default, the task's recommended
// setting (TaskSettings, registry.h), a config file, or the command line (--set and the flags).
enum class ValueSource { kDefault, kTask, kConfig, kCommandLine };
const char* ValueSourceName(ValueSource source);  // "default", "task", "config", "command line"

class Config {
 public:
  // "[section]\nkey = value" -> "section.key". Throws UsageError naming the file and line.
  void LoadIni(const std::string& path);
  // "key=value". Throws UsageError naming the assignment.
  void Set(const std::string& assignment);
  void Set(const std::string& key, const std::string& value,
           ValueSource source = ValueSource::kCommandLine) {
    given_[key] = value;
    given_source_[key] = source;
  }
  bool Has(const std::string& key) const { return given_.count(key) > 0; }
  // A value used unless the key is given (a task's recommended setting): read like a given one,
  // but not given (CheckAllUsed does not ask for it), and its source is kTask. `why` goes into
  // config.ini beside the value.
  void Recommend(const std::string& key, const std::string& value, const std::string& why);
  // The source of a resolved key's value (kDefault for a key nobody read).
  ValueSource SourceOf(const std::string& key) const;
  // Every key given so far (files and --set), with its text.
  const std::map<std::string, std::string>& given() const { return given_; }

  std::string GetString(const std::string& key, const std::string& fallback);
  double GetDouble(const std::string& key, double fallback);
  int GetInt(const std::string& key, int fallback);
  long long GetInt64(const std::string& key, long long fallback);
  bool GetBool(const std::string& key, bool fallback);
  std::vector<int> GetInts(const std::string& key, const std::vector<int>& fallback);
  // A comma-separated list of finite numbers; "none" (or "") is the empty list.
  std::vector<double> GetDoubles(const std::string& key, const std::vector<double>& fallback);

  // Whether some reader asked for key.
  bool WasRead(const std::string& key) const { return resolved_.count(key) > 0; }
  // Throws UsageError naming the first given key nobody read.
  void CheckAllUsed() const;
  // The resolved options as INI text, grouped by section.
  std::string ToIni() const;

 private:
  std::string Raw(const std::string& key, const std::string& fallback);
  static double ParseDouble(const std::string& key, const std::string& text);
  std::map<std::string, std::string> given_;
  std::map<std::string, ValueSource> given_source_;
  std::map<std::string, std::pair<std::string, std::string>> recommended_;  // value, why
  std::map<std::string, std::string> resolved_;
  std::map<std::string, ValueSource> resolved_source_;
};

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_CONFIG_H_
