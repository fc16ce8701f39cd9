#include "core/logger.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace tailsafe::core {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string StreamText(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) out += buf;
  return out;
}

TEST(Logger, WritesCsvAndJsonLines) {
  const fs::path dir = fs::temp_directory_path() / ("tailsafe_log_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    LoggerOptions o;
    o.dir = dir.string();
    o.console = ConsoleMode::kOff;
    Logger log(o);
    log.Log({{"step", 100}, {"return_mean", 1.5}, {"cost_mean", NAN}});
    log.Log({{"step", 200}, {"return_mean", 2.25}, {"cost_mean", 3}});
  }
  EXPECT_EQ(Slurp(dir / "progress.csv"), "step,return_mean,cost_mean\n100,1.5,nan\n200,2.25,3\n");
  // One JSON object per line, columns in order, NaN as null.
  std::istringstream lines(Slurp(dir / "progress.jsonl"));
  std::vector<nlohmann::ordered_json> rows;
  for (std::string line; std::getline(lines, line);)
    rows.push_back(nlohmann::ordered_json::parse(line));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].dump(), R"({"step":100.0,"return_mean":1.5,"cost_mean":null})");
  EXPECT_EQ(rows[1].dump(), R"({"step":200.0,"return_mean":2.25,"cost_mean":3.0})");
  fs::remove_all(dir);
}

TEST(Logger, PlainModePrintsLinesAndAlwaysTheFinalRow) {
  std::FILE* f = std::tmpfile();
  {
    LoggerOptions o;
    o.total_steps = 300;
    o.console = ConsoleMode::kAuto;  // a temporary file is not a terminal: plain lines
    o.plain_interval_s = 3600;
    o.stream = f;
    Logger log(o);
    for (int s = 100; s <= 300; s += 100)
      log.Log({{"step", double(s)}, {"steps_per_s", 50}, {"return_mean", 1}, {"cost_mean", 2}});
  }
  const std::string text = StreamText(f);
  std::fclose(f);
  // The first row and the final row; the middle one falls inside the interval.
  EXPECT_NE(text.find("step 100/300"), std::string::npos) << text;
  EXPECT_EQ(text.find("step 200/300"), std::string::npos) << text;
  EXPECT_NE(text.find("step 300/300 (100%) | 50 steps/s | return 1.00 | cost 2.00"),
            std::string::npos)
      << text;
  EXPECT_EQ(text.find('\r'), std::string::npos);
}

TEST(Logger, LiveModeRewritesOneLine) {
  std::FILE* f = std::tmpfile();
  {
    LoggerOptions o;
    o.total_steps = 1000;
    o.console = ConsoleMode::kLive;
    o.stream = f;
    Logger log(o);
    log.Log({{"step", 500}, {"steps_per_s", 100}});
    log.Log({{"step", 1000}, {"steps_per_s", 100}});
  }
  const std::string text = StreamText(f);
  std::fclose(f);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\r'), 2);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1);  // ended by Finish
  EXPECT_NE(text.find("ETA"), std::string::npos);
}

TEST(Logger, FormatsTheEta) {
  LoggerOptions o;
  o.total_steps = 1000;
  o.console = ConsoleMode::kOff;
  Logger log(o);
  // 250 of 1000 steps in 10 s: 30 s to go.
  EXPECT_NE(log.FormatProgress({{"step", 250}}, 10.0).find("ETA 0m30s"), std::string::npos);
}

TEST(Logger, UnwritableDirectoryThrowsNamingTheFile) {
  LoggerOptions o;
  o.dir = "/nonexistent/dir";
  try {
    Logger log(o);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/progress.csv"), std::string::npos);
  }
}

}  // namespace
}  // namespace tailsafe::core
