// Logger: one scalar row per epoch to progress.csv and progress.jsonl, plus a progress display.
//
// On a terminal the display is one live line rewritten in place (steps, steps/s, return, cost,
// ETA); when the stream is not a terminal (a file, CI) it becomes plain lines printed at most
// every `plain_interval_s` seconds, and always for the final row. The columns are fixed by the
// first row; a later row with other keys is a bug.
#ifndef TAILSAFE_CORE_LOGGER_H_
#define TAILSAFE_CORE_LOGGER_H_

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace tailsafe::core {

using LogRow = std::vector<std::pair<std::string, double>>;

enum class ConsoleMode { kAuto, kLive, kPlain, kOff };

struct LoggerOptions {
  std::string dir;               // where progress.csv / progress.jsonl go; empty: no files
  std::int64_t total_steps = 0;  // for the ETA; 0: unknown
  ConsoleMode console = ConsoleMode::kAuto;  // kAuto: live on a terminal, plain otherwise
  double plain_interval_s = 10.0;
  std::FILE* stream = stderr;  // the progress display (stdout stays free for results)
  // Continue existing files (a resumed run): append rows, do not write the CSV header again.
  bool append = false;
};

class Logger {
 public:
  // Throws std::runtime_error naming the file if it cannot be created (an I/O boundary).
  explicit Logger(const LoggerOptions& options);
  ~Logger();
  Logger(const Logger&) = delete;
  Logger& operator=(const Logger&) = delete;

  // Writes a row. Keys "step", "steps_per_s", "return_mean", "cost_mean" feed the display.
  void Log(const LogRow& row);
  // Columns appended to every row by the owner of the run (e.g. a shield's statistics, which the
  // trainer does not know about); set before the first row.
  void SetRowExtender(std::function<void(LogRow* row)> extend) { extend_ = std::move(extend); }
  // Ends the live line.
  void Finish();

  // The display line for a row (exposed for tests).
  std::string FormatProgress(const LogRow& row, double elapsed_s) const;

 private:
  LoggerOptions options_;
  std::FILE* csv_ = nullptr;
  std::FILE* jsonl_ = nullptr;
  std::vector<std::string> columns_;
  std::function<void(LogRow*)> extend_;
  LogRow extended_;
  bool live_ = false;
  bool live_line_open_ = false;
  std::chrono::steady_clock::time_point start_, last_plain_;
  bool printed_plain_ = false;
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_LOGGER_H_
