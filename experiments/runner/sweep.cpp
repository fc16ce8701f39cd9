#include "experiments/runner/sweep.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/run.h"
#include "experiments/runner/table.h"

namespace tailsafe::experiments {
namespace fs = std::filesystem;

namespace {

using Options = std::map<std::string, std::string>;
using Clock = std::chrono::steady_clock;

constexpr const char kFormatHelp[] =
    "SWEEP.ini:\n"
    "  [sweep]  name, out (default runs/sweeps/<name>), jobs, seeds = 1,2,3, steps = N,\n"
    "           episodes = N (then tailsafe eval after training), config = base.ini (relative to\n"
    "           the sweep file)\n"
    "  [grid]   one axis per key (env, algo, cost_limit, steps or any dotted key such as\n"
    "           algo.lr): values split at ',' or, if the list holds one, at '|'\n"
    "  [set]    key = value fixed for every run\n"
    "Each grid point x seed trains into OUT/runs/<point>__s<seed>/ (log.txt, status.json);\n"
    "a rerun skips finished runs; OUT/results.md and results.csv hold mean +- std over seeds,\n"
    "OUT/failures.csv the failed runs. Exit code 1 if a run failed.\n";

// One grid axis: the key as written in [grid], the config key it sets, its values in order.
struct Axis {
  std::string name;
  std::string key;
  std::vector<std::string> values;
};

// The sweep file, resolved.
struct Sweep {
  std::string file;  // for messages
  std::string name;
  fs::path dir;
  int jobs = 1;  // runs in flight
  std::vector<long long> seeds;
  int episodes = 0;         // evaluation episodes after training; 0: no eval stage
  std::string base_config;  // absolute path, or empty
  Options base;             // the base config's keys
  Options fixed;            // [set] and steps, as config keys
  std::vector<Axis> grid;   // in key order
};

// One grid point x seed.
struct Job {
  std::string id;     // "<point>__s<seed>": the run directory's name
  std::string label;  // "algo=ppo-lag cost_limit=10 seed 1", for progress lines
  std::vector<std::pair<std::string, std::string>> point;  // (axis name, value)
  Options overrides;  // the --set assignments: fixed keys, grid values, train.seed
  Options options;    // base + overrides: recorded in status.json, compared on resume
  fs::path dir;
};

enum class Stage { kNone, kTrain, kEval };

// What status.json says about a job's last attempt.
struct JobStatus {
  std::string state;         // "done", "failed", or empty (no readable status)
  std::string failed_stage;  // "train" or "eval"
  int eval_episodes = 0;     // episodes of the eval.json this sweep wrote
  Options options;
};

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

// The config key a [grid] or [set] name stands for: short names for the train.* keys.
std::string ConfigKey(const std::string& name) {
  static const Options kAliases = {{"env", "train.env"},
                                   {"algo", "train.algo"},
                                   {"cost_limit", "train.cost_limit"},
                                   {"steps", "train.steps"},
                                   {"seed", "train.seed"}};
  const auto it = kAliases.find(name);
  return it == kAliases.end() ? name : it->second;
}

// "a, b, c" -> {a, b, c}; split at '|' instead when the text holds one (list-valued keys).
std::vector<std::string> SplitList(const std::string& where, const std::string& text) {
  if (Trim(text).empty()) throw UsageError(where + " has no values");
  const char sep = text.find('|') != std::string::npos ? '|' : ',';
  std::vector<std::string> out;
  for (std::size_t begin = 0;;) {
    const std::size_t end = text.find(sep, begin);
    const std::string v = Trim(text.substr(begin, end == std::string::npos ? end : end - begin));
    if (v.empty()) throw UsageError(where + ": empty value in '" + text + "'");
    if (std::find(out.begin(), out.end(), v) != out.end())
      throw UsageError(where + ": value '" + v + "' listed twice");
    out.push_back(v);
    if (end == std::string::npos) break;
    begin = end + 1;
  }
  return out;
}

constexpr long long kNoMax = 1LL << 62;

long long ParseInteger(const std::string& where, const std::string& text, long long min,
                       long long max) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno == ERANGE || v < min || v > max) {
    const std::string range = max >= kNoMax
                                  ? ">= " + std::to_string(min)
                                  : "in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
    throw UsageError(where + ": expected an integer " + range + ", got '" + text + "'");
  }
  return v;
}

Sweep ReadSweep(const SweepRequest& request) {
  const std::string& file = request.file;
  if (!fs::is_regular_file(file))
    throw UsageError("tailsafe sweep: cannot read sweep file '" + file + "'");
  const std::string at = "tailsafe sweep: " + file;
  Config ini;
  ini.LoadIni(file);
  static const std::set<std::string> kSweepKeys = {"name",  "out",      "jobs",  "seeds",
                                                   "steps", "episodes", "config"};
  Options sweep, grid, set;
  for (const auto& [key, value] : ini.given()) {
    const auto dot = key.find('.');
    const std::string section = dot == std::string::npos ? "" : key.substr(0, dot);
    const std::string rest = key.substr(dot + 1);
    if (section == "sweep" && kSweepKeys.count(rest))
      sweep[rest] = value;
    else if (section == "sweep")
      throw UsageError(at + ": unknown key '" + rest +
                       "' in [sweep] (known: name, out, jobs, seeds, steps, episodes, config)");
    else if (section == "grid")
      grid[rest] = value;
    else if (section == "set")
      set[rest] = value;
    else if (section.empty())
      throw UsageError(at + ": key '" + key + "' outside [sweep], [grid] or [set]");
    else
      throw UsageError(at + ": unknown section [" + section + "] (known: [sweep], [grid], [set])");
  }
  auto get = [&](const std::string& k, const std::string& fallback) {
    const auto it = sweep.find(k);
    return it == sweep.end() ? fallback : it->second;
  };

  Sweep s;
  s.file = file;
  s.name = get("name", fs::path(file).stem().string());
  if (s.name.empty() || s.name.find('/') != std::string::npos)
    throw UsageError(at + ": [sweep] name '" + s.name + "' must be non-empty and without '/'");
  s.dir = !request.out.empty() ? request.out : get("out", "runs/sweeps/" + s.name);
  if (s.dir.empty()) throw UsageError(at + ": [sweep] out is empty");
  const long cores = ::sysconf(_SC_NPROCESSORS_ONLN);
  s.jobs = static_cast<int>(ParseInteger(
      at + ": [sweep] jobs", get("jobs", std::to_string(std::max(1L, cores))), 1, 4096));
  if (request.jobs > 0) s.jobs = request.jobs;
  for (const std::string& seed : SplitList(at + ": [sweep] seeds", get("seeds", "1")))
    s.seeds.push_back(ParseInteger(at + ": [sweep] seeds", seed, 0, kNoMax));
  if (sweep.count("episodes"))
    s.episodes =
        static_cast<int>(ParseInteger(at + ": [sweep] episodes", sweep["episodes"], 1, 1000000000));
  if (sweep.count("config")) {
    fs::path p = sweep["config"];
    if (p.is_relative()) p = fs::path(file).parent_path() / p;
    if (!fs::is_regular_file(p))
      throw UsageError(at + ": [sweep] config '" + p.string() + "' cannot be read");
    s.base_config = fs::absolute(p).lexically_normal().string();
    Config base;
    base.LoadIni(s.base_config);
    s.base = base.given();
  }

  // Every config key comes from one place only.
  std::map<std::string, std::string> source;
  auto claim = [&](const std::string& key, const std::string& where) {
    if (key == "train.seed")
      throw UsageError(at + ": " + where + ": seeds come from [sweep] seeds");
    if (source.count(key))
      throw UsageError(at + ": " + where + " sets '" + key + "', already set by " + source[key]);
    source[key] = where;
  };
  if (sweep.count("steps")) {
    claim("train.steps", "[sweep] steps");
    s.fixed["train.steps"] =
        std::to_string(ParseInteger(at + ": [sweep] steps", sweep["steps"], 1, kNoMax));
  }
  for (const auto& [name, value] : set) {
    claim(ConfigKey(name), "[set] " + name);
    if (value.empty()) throw UsageError(at + ": [set] " + name + " has no value");
    s.fixed[ConfigKey(name)] = value;
  }
  for (const auto& [name, text] : grid) {
    claim(ConfigKey(name), "[grid] " + name);
    s.grid.push_back({name, ConfigKey(name), SplitList(at + ": [grid] " + name, text)});
  }
  if (s.grid.empty())
    throw UsageError(at + ": no [grid] section (one axis per key, e.g. algo = ppo-lag, cpo)");
  for (const char* key : {"train.env", "train.algo"})
    if (!source.count(key) && !s.base.count(key))
      throw UsageError(at + ": no " + std::string(key) +
                       " (give it in [grid] or [set], or in the base config)");
  return s;
}

// A directory name from grid values: letters, digits and ._+-= kept, anything else '_'; long
// names are cut and end in a hash of the whole.
std::string PointId(const std::vector<std::pair<std::string, std::string>>& point) {
  std::string id;
  for (const auto& [name, value] : point) {
    id += id.empty() ? "" : "__";
    for (char c : name + "=" + value)
      id += std::isalnum(static_cast<unsigned char>(c)) || std::strchr("._+-=", c) ? c : '_';
  }
  constexpr std::size_t kMax = 160;
  if (id.size() <= kMax) return id;
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a
  for (const auto& [name, value] : point)
    for (char c : name + "=" + value + "\n")
      h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return id.substr(0, kMax - 17) + "-" + hex;
}

// The Cartesian product of the axes (last axis fastest) x seeds.
std::vector<Job> MakeJobs(const Sweep& s) {
  std::vector<Job> jobs;
  std::set<std::string> ids;
  std::vector<std::size_t> index(s.grid.size(), 0);
  for (;;) {
    Job proto;
    for (std::size_t a = 0; a < s.grid.size(); ++a) {
      const std::string& value = s.grid[a].values[index[a]];
      proto.point.emplace_back(s.grid[a].name, value);
      proto.label += (a ? " " : "") + s.grid[a].name + "=" + value;
      proto.overrides[s.grid[a].key] = value;
    }
    for (const auto& [key, value] : s.fixed) proto.overrides[key] = value;
    const std::string point_id = PointId(proto.point);
    for (long long seed : s.seeds) {
      Job j = proto;
      j.id = point_id + "__s" + std::to_string(seed);
      j.label += " seed " + std::to_string(seed);
      j.overrides["train.seed"] = std::to_string(seed);
      j.options = s.base;
      for (const auto& [key, value] : j.overrides) j.options[key] = value;
      j.dir = s.dir / "runs" / j.id;
      if (!ids.insert(j.id).second)
        throw UsageError("tailsafe sweep: " + s.file +
                         ": two grid points map to the run directory '" + j.id +
                         "' (values that differ only in punctuation)");
      jobs.push_back(std::move(j));
    }
    std::size_t a = s.grid.size();
    while (a > 0 && ++index[a - 1] == s.grid[a - 1].values.size()) index[--a] = 0;
    if (a == 0) break;
  }
  return jobs;
}

JobStatus ReadStatus(const fs::path& file) {
  JobStatus st;
  if (!fs::exists(file)) return st;
  try {
    const nlohmann::json doc = nlohmann::json::parse(ReadFile(file));
    st.state = doc.value("state", "");
    st.failed_stage = doc.value("failed_stage", "");
    st.eval_episodes = doc.value("eval_episodes", 0);
    if (doc.contains("options"))
      for (const auto& [key, value] : doc.at("options").items())
        st.options[key] = value.get<std::string>();
  } catch (const nlohmann::json::exception&) {
    return JobStatus{};  // unreadable: the job runs again
  } catch (const UsageError&) {
    return JobStatus{};
  }
  return st;
}

void WriteStatus(const Job& j, const std::string& state, const std::string& failed_stage,
                 int exit_code, const std::string& error, int eval_episodes) {
  nlohmann::ordered_json doc = {
      {"state", state}, {"failed_stage", failed_stage},   {"exit_code", exit_code},
      {"error", error}, {"eval_episodes", eval_episodes}, {"options", j.options}};
  WriteFileAtomically(j.dir / "status.json", doc.dump(2) + "\n");
}

// What a job still needs. Throws UsageError if it finished with options the sweep no longer has.
Stage NextStage(const Sweep& s, const Job& j) {
  const JobStatus st = ReadStatus(j.dir / "status.json");
  const bool trained =
      (st.state == "done" || st.failed_stage == "eval") && fs::exists(j.dir / "summary.json");
  if (!trained) return Stage::kTrain;
  if (st.options != j.options) {
    std::set<std::string> keys;
    for (const Options* o : {&st.options, &j.options})
      for (const auto& kv : *o) keys.insert(kv.first);
    for (const std::string& k : keys) {
      const auto was = st.options.find(k), now = j.options.find(k);
      const std::string a = was == st.options.end() ? "unset" : was->second;
      const std::string b = now == j.options.end() ? "unset" : now->second;
      if (a != b)
        throw UsageError("tailsafe sweep: '" + j.dir.string() + "' finished with " + k + " = " + a +
                         ", the sweep now gives " + b +
                         "; delete that directory or use another --out");
    }
  }
  if (s.episodes == 0) return Stage::kNone;
  const bool evaluated =
      st.state == "done" && st.eval_episodes == s.episodes && fs::exists(j.dir / "eval.json");
  return evaluated ? Stage::kNone : Stage::kEval;
}

std::string SelfExe() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0)
    throw std::runtime_error(std::string("cannot resolve /proc/self/exe: ") + std::strerror(errno));
  return std::string(buf, static_cast<std::size_t>(n));
}

std::string CommandLine(const std::vector<std::string>& args) {
  std::string out = "tailsafe";
  for (const std::string& a : args) {
    const bool plain =
        !a.empty() &&
        a.find_first_not_of(
            "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._+-=/:,@%") ==
            std::string::npos;
    out += " " + (plain ? a : "'" + a + "'");
  }
  return out;
}

// Starts `tailsafe ARGS` with stdin from /dev/null and stdout and stderr appended to log, after
// a first line with the command.
pid_t Spawn(const std::string& exe, const std::vector<std::string>& args, const fs::path& log,
            bool truncate) {
  {
    std::ofstream out(log, truncate ? std::ios::trunc : std::ios::app);
    out << "$ " << CommandLine(args) << "\n";
    if (!out) throw std::runtime_error("cannot write '" + log.string() + "'");
  }
  const std::string log_path = log.string();
  std::vector<char*> argv = {const_cast<char*>(exe.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    // The child: only async-signal-safe calls until exec.
    const int fd = ::open(log_path.c_str(), O_WRONLY | O_APPEND);
    const int null = ::open("/dev/null", O_RDONLY);
    if (fd < 0 || null < 0) ::_exit(126);
    ::dup2(null, STDIN_FILENO);
    ::dup2(fd, STDOUT_FILENO);
    ::dup2(fd, STDERR_FILENO);
    ::execv(exe.c_str(), argv.data());
    static const char kMsg[] = "tailsafe sweep: cannot execute the tailsafe binary\n";
    [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, kMsg, sizeof kMsg - 1);
    ::_exit(127);
  }
  return pid;
}

// The last non-empty output line of a log (its error message), cut to 300 characters.
std::string LastLine(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line)) {
    line = Trim(line.substr(line.rfind('\r') == std::string::npos ? 0 : line.rfind('\r') + 1));
    if (!line.empty() && line.rfind("$ tailsafe ", 0) != 0) last = line;
  }
  return last.size() > 300 ? last.substr(0, 300) + "..." : last;
}

}  // namespace

const char* SweepFileHelp() { return kFormatHelp; }

int RunSweep(const SweepRequest& request) {
  if (request.file.empty())
    throw UsageError("tailsafe sweep: give the sweep file (tailsafe sweep SWEEP.ini)");
  if (request.jobs < 0)
    throw UsageError("tailsafe sweep: --jobs must be at least 1, got " +
                     std::to_string(request.jobs));
  const Sweep sweep = ReadSweep(request);
  std::vector<Job> jobs = MakeJobs(sweep);

  // One sweep at a time per directory. The runs inherit the lock, so runs orphaned by a killed
  // sweep keep a new sweep from deleting their directories under them.
  std::error_code ec;
  fs::create_directories(sweep.dir / "runs", ec);
  if (ec)
    throw UsageError("tailsafe sweep: cannot create '" + (sweep.dir / "runs").string() +
                     "': " + ec.message());
  const int lock = ::open((sweep.dir / ".lock").c_str(), O_RDWR | O_CREAT, 0644);
  if (lock < 0 || ::flock(lock, LOCK_EX | LOCK_NB) != 0)
    throw UsageError("tailsafe sweep: '" + sweep.dir.string() +
                     "' is in use by another tailsafe sweep");

  std::vector<Stage> todo;
  for (const Job& j : jobs) todo.push_back(NextStage(sweep, j));
  const std::string exe = SelfExe();
  const std::size_t total = jobs.size();
  std::fprintf(stderr,
               "tailsafe sweep %s: %zu runs (%zu grid points x %zu seeds), %d in parallel, in %s\n",
               sweep.name.c_str(), total, total / sweep.seeds.size(), sweep.seeds.size(),
               sweep.jobs, sweep.dir.string().c_str());

  // Skip what is finished; queue the rest in grid order.
  std::deque<std::size_t> queue;
  int skipped = 0, done = 0;
  for (std::size_t i = 0; i < total; ++i) {
    if (todo[i] != Stage::kNone) {
      queue.push_back(i);
      continue;
    }
    std::fprintf(stderr, "[%zu/%zu] skipping %s (finished)\n", i + 1, total, jobs[i].label.c_str());
    ++skipped;
  }
  struct Running {
    std::size_t job;
    Stage stage;
  };
  std::map<pid_t, Running> running;
  std::vector<Clock::time_point> started(total);
  std::map<std::size_t, std::vector<std::string>> failure_rows;  // job -> stage, exit code, error
  auto start = [&](std::size_t i, Stage stage) {
    const Job& j = jobs[i];
    std::vector<std::string> a;
    if (stage == Stage::kTrain) {
      fs::remove_all(j.dir);  // a failed or unfinished attempt
      fs::create_directories(j.dir);
      a = {"train"};
      if (!sweep.base_config.empty()) a.insert(a.end(), {"--config", sweep.base_config});
      for (const auto& [key, value] : j.overrides) a.insert(a.end(), {"--set", key + "=" + value});
      a.insert(a.end(), {"--run-dir", j.dir.string()});
      started[i] = Clock::now();
    } else {
      fs::remove(j.dir / "eval.json");
      a = {"eval", j.dir.string(), "--episodes", std::to_string(sweep.episodes)};
      if (todo[i] == Stage::kEval) started[i] = Clock::now();
    }
    const pid_t pid = Spawn(exe, a, j.dir / "log.txt", stage == Stage::kTrain);
    running[pid] = {i, stage};
    std::fprintf(stderr, "[%zu/%zu] %s %s\n", i + 1, total,
                 stage == Stage::kTrain ? "running" : "evaluating", j.label.c_str());
  };

  while (!queue.empty() || !running.empty()) {
    while (running.size() < static_cast<std::size_t>(sweep.jobs) && !queue.empty()) {
      start(queue.front(), todo[queue.front()]);
      queue.pop_front();
    }
    int wstatus = 0;
    const pid_t pid = ::waitpid(-1, &wstatus, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const Running r = it->second;
    running.erase(it);
    const Job& j = jobs[r.job];
    const bool train = r.stage == Stage::kTrain;
    int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
    std::string error;
    if (!WIFEXITED(wstatus))
      error = "killed by signal " + std::to_string(WTERMSIG(wstatus)) + " (" +
              strsignal(WTERMSIG(wstatus)) + ")";
    else if (code != 0)
      error = LastLine(j.dir / "log.txt");
    else if (!fs::exists(j.dir / (train ? "summary.json" : "eval.json")))
      error = std::string("exited 0 without writing ") + (train ? "summary.json" : "eval.json");
    if (code != 0 && error.empty()) error = "exit " + std::to_string(code) + " without output";
    if (error.empty() && train && sweep.episodes > 0) {
      start(r.job, Stage::kEval);
      continue;
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - started[r.job]).count();
    if (error.empty()) {
      WriteStatus(j, "done", "", 0, "", sweep.episodes);
      ++done;
      std::fprintf(stderr, "[%zu/%zu] done %s (%.1f s)\n", r.job + 1, total, j.label.c_str(),
                   seconds);
    } else {
      WriteStatus(j, "failed", train ? "train" : "eval", code, error, 0);
      failure_rows[r.job] = {train ? "train" : "eval", std::to_string(code), error};
      std::fprintf(stderr, "[%zu/%zu] FAILED (exit %d): %s: %s\n", r.job + 1, total, code,
                   j.label.c_str(), error.c_str());
    }
  }

  // failures.csv: the runs that failed in this invocation (header only when none did).
  std::string csv;
  for (const Axis& a : sweep.grid) csv += CsvField(a.name) + ",";
  csv += "seed,stage,exit_code,error,log\n";
  for (const auto& [i, row] : failure_rows) {
    for (const auto& [name, value] : jobs[i].point) csv += CsvField(value) + ",";
    csv += jobs[i].overrides.at("train.seed");
    for (const std::string& cell : row) csv += "," + CsvField(cell);
    csv += "," + CsvField((jobs[i].dir / "log.txt").string()) + "\n";
  }
  WriteFileAtomically(sweep.dir / "failures.csv", csv);

  // The results: one row per grid point, in grid order, over the finished seeds.
  std::vector<RunRecord> records;
  std::vector<std::string> group_by;
  for (const Axis& a : sweep.grid) group_by.push_back(a.name);
  for (std::size_t i = 0; i < total; ++i) {
    RunRecord r;
    if (failure_rows.count(i)) {
      r.dir = jobs[i].dir.string();
      r.failed = true;
    } else {
      r = CollectRuns({jobs[i].dir.string()}).front();
    }
    for (const auto& [name, value] : jobs[i].point) r.options[name] = value;
    records.push_back(std::move(r));
  }
  const std::string md = FormatTable(records, group_by, DefaultTableColumns(),
                                     {.format = "md", .failed_column = true});
  WriteFileAtomically(sweep.dir / "results.md", md);
  WriteFileAtomically(sweep.dir / "results.csv",
                      FormatTable(records, group_by, DefaultTableColumns(),
                                  {.format = "csv", .failed_column = true}));
  std::cout << md;
  const std::size_t failed = failure_rows.size();
  const std::string see = failed == 0 ? "" : " (" + (sweep.dir / "failures.csv").string() + ")";
  std::fprintf(stderr,
               "tailsafe sweep %s: %zu runs: %d skipped (finished before), %d done, %zu failed%s\n",
               sweep.name.c_str(), total, skipped, done, failed, see.c_str());
  std::fprintf(stderr, "wrote %s, %s\n", (sweep.dir / "results.md").string().c_str(),
               (sweep.dir / "results.csv").string().c_str());
  ::close(lock);
  return failed == 0 ? 0 : 1;
}

}  // namespace tailsafe::experiments
