#include "core/logger.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "core/check.h"

namespace tailsafe::core {
namespace {

double Find(const LogRow& row, const char* key, double fallback) {
  for (const auto& [k, v] : row)
    if (k == key) return v;
  return fallback;
}

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long total = std::lround(s);
  char buf[32];
  if (total >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", total / 3600, total / 60 % 60);
  else
    std::snprintf(buf, sizeof buf, "%ldm%02lds", total / 60, total % 60);
  return buf;
}

std::string CsvNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::FILE* OpenOrThrow(const std::string& path, bool append) {
  std::FILE* f = std::fopen(path.c_str(), append ? "a" : "w");
  if (!f) throw std::runtime_error("cannot create '" + path + "'");
  return f;
}

}  // namespace

Logger::Logger(const LoggerOptions& options)
    : options_(options), start_(std::chrono::steady_clock::now()), last_plain_(start_) {
  if (!options_.dir.empty()) {
    csv_ = OpenOrThrow(options_.dir + "/progress.csv", options_.append);
    jsonl_ = OpenOrThrow(options_.dir + "/progress.jsonl", options_.append);
  }
  switch (options_.console) {
    case ConsoleMode::kAuto:
      live_ = options_.stream && ::isatty(::fileno(options_.stream));
      break;
    case ConsoleMode::kLive:
      live_ = true;
      break;
    default:
      live_ = false;
  }
}

Logger::~Logger() {
  Finish();
  if (csv_) std::fclose(csv_);
  if (jsonl_) std::fclose(jsonl_);
}

std::string Logger::FormatProgress(const LogRow& row, double elapsed_s) const {
  const double step = Find(row, "step", 0);
  const double sps = Find(row, "steps_per_s", elapsed_s > 0 ? step / elapsed_s : 0);
  char buf[256];
  int n = std::snprintf(buf, sizeof buf, "step %.0f", step);
  if (options_.total_steps > 0) {
    const double pct = 100.0 * step / static_cast<double>(options_.total_steps);
    n += std::snprintf(buf + n, sizeof buf - n, "/%lld (%3.0f%%)",
                       static_cast<long long>(options_.total_steps), pct);
  }
  n += std::snprintf(buf + n, sizeof buf - n, " | %.0f steps/s", sps);
  const double ret = Find(row, "return_mean", NAN), cost = Find(row, "cost_mean", NAN);
  if (!std::isnan(ret)) n += std::snprintf(buf + n, sizeof buf - n, " | return %.2f", ret);
  if (!std::isnan(cost)) n += std::snprintf(buf + n, sizeof buf - n, " | cost %.2f", cost);
  if (options_.total_steps > 0 && step > 0) {
    const double eta = elapsed_s * (static_cast<double>(options_.total_steps) - step) / step;
    std::snprintf(buf + n, sizeof buf - n, " | ETA %s", FormatDuration(std::max(0.0, eta)).c_str());
  }
  return buf;
}

void Logger::Log(const LogRow& given) {
  const LogRow* rowp = &given;
  if (extend_) {
    extended_ = given;
    extend_(&extended_);
    rowp = &extended_;
  }
  const LogRow& row = *rowp;
  if (columns_.empty()) {
    for (const auto& [k, v] : row) columns_.push_back(k);
    if (csv_ && !options_.append) {
      for (std::size_t i = 0; i < columns_.size(); ++i)
        std::fprintf(csv_, "%s%s", i ? "," : "", columns_[i].c_str());
      std::fputc('\n', csv_);
    }
  }
  TS_CHECK_EQ(row.size(), columns_.size()) << "log rows must keep the first row's columns";
  for (std::size_t i = 0; i < row.size(); ++i)
    TS_CHECK(row[i].first == columns_[i]) << "column " << i << " is " << row[i].first;
  if (csv_) {
    for (std::size_t i = 0; i < row.size(); ++i)
      std::fprintf(csv_, "%s%s", i ? "," : "", CsvNumber(row[i].second).c_str());
    std::fputc('\n', csv_);
    std::fflush(csv_);
  }
  if (jsonl_) {
    nlohmann::ordered_json line = nlohmann::ordered_json::object();
    for (const auto& [key, value] : row) {
      if (std::isfinite(value))
        line[key] = value;
      else
        line[key] = nullptr;  // JSON has no NaN or infinity
    }
    std::fprintf(jsonl_, "%s\n", line.dump().c_str());
    std::fflush(jsonl_);
  }
  if (options_.console == ConsoleMode::kOff || !options_.stream) return;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const std::string text = FormatProgress(row, elapsed);
  if (live_) {
    std::fprintf(options_.stream, "\r\033[K%s", text.c_str());
    live_line_open_ = true;
  } else {
    const bool final_row = options_.total_steps > 0 &&
                           Find(row, "step", 0) >= static_cast<double>(options_.total_steps);
    const double since = std::chrono::duration<double>(now - last_plain_).count();
    if (!printed_plain_ || final_row || since >= options_.plain_interval_s) {
      std::fprintf(options_.stream, "%s\n", text.c_str());
      last_plain_ = now;
      printed_plain_ = true;
    }
  }
  std::fflush(options_.stream);
}

void Logger::Finish() {
  if (live_line_open_ && options_.stream) {
    std::fputc('\n', options_.stream);
    std::fflush(options_.stream);
  }
  live_line_open_ = false;
}

}  // namespace tailsafe::core
