#include "experiments/runner/sweep.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <list>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/run.h"
#include "experiments/runner/table.h"

#ifdef TAILSAFE_MPI
#include <mpi.h>
#endif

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

// kResume: `train --resume` from the state.bin of an attempt that was killed (a sweep run with
// train.checkpoint_every > 0).
enum class Stage { kNone, kTrain, kResume, kEval };

// What status.json says about a job's last attempt.
struct JobStatus {
  std::string state;         // "done", "failed", "running" (an attempt started), or empty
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

// status.json: "running" while an attempt is in progress, then "done" or "failed".
void WriteStatus(const fs::path& dir, const Options& options, const std::string& state,
                 const std::string& failed_stage = "", int exit_code = 0,
                 const std::string& error = "", int eval_episodes = 0) {
  nlohmann::ordered_json doc = {{"state", state}};
  if (state != "running")
    doc.update(nlohmann::ordered_json{{"failed_stage", failed_stage},
                                      {"exit_code", exit_code},
                                      {"error", error},
                                      {"eval_episodes", eval_episodes}});
  doc["options"] = options;
  WriteFileAtomically(dir / "status.json", doc.dump(2) + "\n");
}

// What a job still needs. Throws UsageError if it finished with options the sweep no longer has.
Stage NextStage(const Sweep& s, const Job& j) {
  const JobStatus st = ReadStatus(j.dir / "status.json");
  const bool trained =
      (st.state == "done" || st.failed_stage == "eval") && fs::exists(j.dir / "summary.json");
  if (!trained) {
    // An attempt that was killed after a periodic checkpoint continues from it (a resumed run
    // ends with the uninterrupted run's numbers; run.h), if it ran with these very options.
    const bool resumable = st.state == "running" && st.options == j.options &&
                           fs::exists(j.dir / "state.bin") && fs::exists(j.dir / "config.ini");
    return resumable ? Stage::kResume : Stage::kTrain;
  }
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
// a first line with the command. die_with_parent: the child gets SIGKILL when this process dies
// (MPI workers: a rank killed by its launcher takes its run with it even where the launcher
// kills only the rank, not its process group as Open MPI's mpirun does; the local runner's
// children outlive it and keep the sweep's lock, see Prepare). Serialised: a child forked by one
// runner thread must not inherit the log another thread has open.
pid_t Spawn(const std::string& exe, const std::vector<std::string>& args, const fs::path& log,
            bool truncate, bool die_with_parent) {
  static std::mutex spawning;
  const std::lock_guard<std::mutex> hold(spawning);
  const pid_t parent = ::getpid();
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
    if (die_with_parent &&
        (::prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || ::getppid() != parent))  // died before prctl
      ::_exit(125);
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

// One stage of a job: `tailsafe ARGS` as a child process.
struct StagePlan {
  bool train = true;    // train (summary.json) or eval (eval.json)
  bool resume = false;  // train --resume in the directory as it is (else a fresh directory)
  std::vector<std::string> args;
};

// Everything needed to run a job, without the sweep: what an MPI worker receives.
struct JobPlan {
  std::size_t index = 0, total = 0;  // for the "[i/N]" progress lines
  std::string label;
  std::string dir;
  std::vector<StagePlan> stages;
  Options options;   // for status.json
  int episodes = 0;  // the eval stage's, for status.json
};

// How a job's attempt ended: failed_stage empty if every stage finished.
struct JobOutcome {
  std::string failed_stage;
  int exit_code = 0;
  std::string error;
  double seconds = 0;
};

JobPlan PlanJob(const Sweep& s, const Job& j, std::size_t index, std::size_t total, Stage first) {
  JobPlan p{index, total, j.label, j.dir.string(), {}, j.options, s.episodes};
  if (first == Stage::kResume)
    p.stages.push_back({true, true, {"train", "--resume", j.dir.string(), "--quiet"}});
  if (first == Stage::kTrain) {
    StagePlan train{true, false, {"train"}};
    if (!s.base_config.empty()) train.args.insert(train.args.end(), {"--config", s.base_config});
    for (const auto& [key, value] : j.overrides)
      train.args.insert(train.args.end(), {"--set", key + "=" + value});
    train.args.insert(train.args.end(), {"--run-dir", j.dir.string()});
    p.stages.push_back(std::move(train));
  }
  if (s.episodes > 0)
    p.stages.push_back(
        {false, false, {"eval", j.dir.string(), "--episodes", std::to_string(s.episodes)}});
  return p;
}

// Runs a job's stages one after the other (a stage only after the previous one finished);
// `where` ends its progress lines (" (rank 3)").
JobOutcome Execute(const std::string& exe, const JobPlan& p, const std::string& where,
                   bool die_with_parent) {
  const auto t0 = Clock::now();
  JobOutcome o;
  const fs::path dir = p.dir;
  for (const StagePlan& stage : p.stages) {
    const char* name = stage.train ? "train" : "eval";
    const fs::path output = dir / (stage.train ? "summary.json" : "eval.json");
    pid_t pid = -1;
    try {
      if (stage.train && !stage.resume) {
        fs::remove_all(dir);  // a failed or unfinished attempt
        fs::create_directories(dir);
        WriteStatus(dir, p.options, "running");
      } else if (!stage.train) {
        fs::remove(output);
      }
      const bool fresh = stage.train && !stage.resume;
      pid = Spawn(exe, stage.args, dir / "log.txt", fresh, die_with_parent);
    } catch (const std::exception& e) {
      o = {name, -1, std::string("cannot start: ") + e.what(), 0};
      break;
    }
    std::fprintf(stderr, "[%zu/%zu] %s %s%s\n", p.index + 1, p.total,
                 !stage.train   ? "evaluating"
                 : stage.resume ? "resuming"
                                : "running",
                 p.label.c_str(), where.c_str());
    int wstatus = 0;
    while (::waitpid(pid, &wstatus, 0) < 0) {
      if (errno != EINTR) {
        o = {name, -1, std::string("waitpid: ") + std::strerror(errno), 0};
        break;
      }
    }
    if (!o.error.empty()) break;
    const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
    std::string error;
    if (!WIFEXITED(wstatus))
      error = "killed by signal " + std::to_string(WTERMSIG(wstatus)) + " (" +
              strsignal(WTERMSIG(wstatus)) + ")";
    else if (code != 0)
      error = LastLine(dir / "log.txt");
    else if (!fs::exists(output))
      error = "exited 0 without writing " + output.filename().string();
    if (code != 0 && error.empty()) error = "exit " + std::to_string(code) + " without output";
    if (!error.empty()) {
      o = {name, code, error, 0};
      break;
    }
  }
  o.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  // Written by the runner, not by MPI's rank 0, so that the ranks' file writes run in parallel.
  try {
    if (o.failed_stage.empty())
      WriteStatus(dir, p.options, "done", "", 0, "", p.episodes);
    else
      WriteStatus(dir, p.options, "failed", o.failed_stage, o.exit_code, o.error);
  } catch (const std::exception& e) {
    o = {"status", -1, std::string("cannot write status.json: ") + e.what(), o.seconds};
  }
  return o;
}

// A sweep being run: the jobs, what each still needs, the tallies.
struct SweepRun {
  Sweep sweep;
  std::vector<Job> jobs;
  std::vector<Stage> todo;
  std::deque<std::size_t> queue;  // the jobs to run, in grid order
  int lock = -1;
  int skipped = 0, done = 0;
  std::map<std::size_t, std::vector<std::string>> failure_rows;  // job -> stage, exit code, error
};

// Reads the sweep, takes its directory's lock and decides what each job still needs.
// `runners` describes the parallelism for the first progress line.
SweepRun Prepare(const SweepRequest& request,
                 const std::function<std::string(const Sweep&)>& runners) {
  SweepRun run;
  run.sweep = ReadSweep(request);
  const Sweep& sweep = run.sweep;
  run.jobs = MakeJobs(sweep);

  // One sweep at a time per directory. The runs inherit the lock, so runs orphaned by a killed
  // sweep keep a new sweep from deleting their directories under them.
  std::error_code ec;
  fs::create_directories(sweep.dir / "runs", ec);
  if (ec)
    throw UsageError("tailsafe sweep: cannot create '" + (sweep.dir / "runs").string() +
                     "': " + ec.message());
  run.lock = ::open((sweep.dir / ".lock").c_str(), O_RDWR | O_CREAT, 0644);
  if (run.lock < 0 || ::flock(run.lock, LOCK_EX | LOCK_NB) != 0)
    throw UsageError("tailsafe sweep: '" + sweep.dir.string() +
                     "' is in use by another tailsafe sweep");

  for (const Job& j : run.jobs) run.todo.push_back(NextStage(sweep, j));
  const std::size_t total = run.jobs.size();
  std::fprintf(stderr, "tailsafe sweep %s: %zu runs (%zu grid points x %zu seeds), %s, in %s\n",
               sweep.name.c_str(), total, total / sweep.seeds.size(), sweep.seeds.size(),
               runners(sweep).c_str(), sweep.dir.string().c_str());
  for (std::size_t i = 0; i < total; ++i) {
    if (run.todo[i] != Stage::kNone) {
      run.queue.push_back(i);
      continue;
    }
    std::fprintf(stderr, "[%zu/%zu] skipping %s (finished)\n", i + 1, total,
                 run.jobs[i].label.c_str());
    ++run.skipped;
  }
  return run;
}

JobPlan PlanJob(const SweepRun& run, std::size_t i) {
  return PlanJob(run.sweep, run.jobs[i], i, run.jobs.size(), run.todo[i]);
}

// The tallies of a job that ended (its runner wrote status.json), and its progress line.
void Record(SweepRun& run, std::size_t i, const JobOutcome& o) {
  const Job& j = run.jobs[i];
  const std::size_t total = run.jobs.size();
  if (o.failed_stage.empty()) {
    ++run.done;
    std::fprintf(stderr, "[%zu/%zu] done %s (%.1f s)\n", i + 1, total, j.label.c_str(), o.seconds);
  } else {
    run.failure_rows[i] = {o.failed_stage, std::to_string(o.exit_code), o.error};
    std::fprintf(stderr, "[%zu/%zu] FAILED (exit %d): %s: %s\n", i + 1, total, o.exit_code,
                 j.label.c_str(), o.error.c_str());
  }
}

// failures.csv and the results tables; returns the exit code.
int Finish(SweepRun& run) {
  const Sweep& sweep = run.sweep;
  const std::vector<Job>& jobs = run.jobs;
  const std::size_t total = jobs.size();
  // failures.csv: the runs that failed in this invocation (header only when none did).
  std::string csv;
  for (const Axis& a : sweep.grid) csv += CsvField(a.name) + ",";
  csv += "seed,stage,exit_code,error,log\n";
  for (const auto& [i, row] : run.failure_rows) {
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
    if (run.failure_rows.count(i)) {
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
  std::cout << md << std::flush;
  const std::size_t failed = run.failure_rows.size();
  const std::string see = failed == 0 ? "" : " (" + (sweep.dir / "failures.csv").string() + ")";
  std::fprintf(stderr,
               "tailsafe sweep %s: %zu runs: %d skipped (finished before), %d done, %zu failed%s\n",
               sweep.name.c_str(), total, run.skipped, run.done, failed, see.c_str());
  std::fprintf(stderr, "wrote %s, %s\n", (sweep.dir / "results.md").string().c_str(),
               (sweep.dir / "results.csv").string().c_str());
  ::close(run.lock);
  return failed == 0 ? 0 : 1;
}

void CheckRequest(const SweepRequest& request) {
  if (request.file.empty())
    throw UsageError("tailsafe sweep: give the sweep file (tailsafe sweep SWEEP.ini)");
  if (request.jobs < 0)
    throw UsageError("tailsafe sweep: --jobs must be at least 1, got " +
                     std::to_string(request.jobs));
}

// The local runner: sweep.jobs threads, each taking the next job of the queue and running its
// stages as child processes.
int RunLocal(const SweepRequest& request) {
  SweepRun run =
      Prepare(request, [](const Sweep& s) { return std::to_string(s.jobs) + " in parallel"; });
  const std::string exe = SelfExe();
  std::mutex m;  // the queue, the tallies, status.json
  const auto runner = [&] {
    for (;;) {
      JobPlan plan;
      {
        const std::lock_guard<std::mutex> hold(m);
        if (run.queue.empty()) return;
        plan = PlanJob(run, run.queue.front());
        run.queue.pop_front();
      }
      const JobOutcome o = Execute(exe, plan, "", false);
      const std::lock_guard<std::mutex> hold(m);
      Record(run, plan.index, o);
    }
  };
  const std::size_t threads = std::min(run.queue.size(), static_cast<std::size_t>(run.sweep.jobs));
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(runner);
  runner();
  for (std::thread& t : pool) t.join();
  return Finish(run);
}

#ifdef TAILSAFE_MPI
// The MPI runner. Rank 0 coordinates: it reads the sweep, holds its lock, hands one job at a
// time to each free runner (--jobs per worker rank, default 1), writes status.json as each ends
// and the tables at the end. Ranks 1..N-1 run what they are given as child processes, exactly as
// the local runner does, so the run directories are the same bit for bit. Every message is
// JSON: a worker's report (the job it ran and its outcome, or {} when it starts) asks for the
// next job; the reply is a JobPlan, or {} to stop. Waiting is by polling (MPI_Iprobe and a 5 ms
// sleep), not by blocking receives, which Open MPI turns into busy loops that would take the
// cores from the runs. If any rank dies, the launcher ends the sweep (MPI's default error
// handling); a rerun skips what finished (status.json is written as each job ends) and reruns
// the rest, the runs the dead ranks held included.
constexpr int kTagReport = 1, kTagAssign = 2;

double ThreadCpuSeconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Replies in flight (rank 0): sent without waiting, since over shared memory a blocking send
// waits for the receiver's next poll (2.7 ms per reply measured here, against 15 us over TCP).
struct Outbox {
  std::list<std::pair<std::string, MPI_Request>> sends;
  void Post(std::string text, int dest, int tag) {
    auto& s = sends.emplace_back(std::move(text), MPI_REQUEST_NULL);
    MPI_Isend(s.first.data(), static_cast<int>(s.first.size()), MPI_CHAR, dest, tag, MPI_COMM_WORLD,
              &s.second);
  }
  void Reap() {
    for (auto it = sends.begin(); it != sends.end();) {
      int done = 0;
      MPI_Test(&it->second, &done, MPI_STATUS_IGNORE);
      it = done ? sends.erase(it) : std::next(it);
    }
  }
  ~Outbox() {
    for (auto& s : sends) MPI_Wait(&s.second, MPI_STATUS_IGNORE);
  }
};

std::string Receive(int source, int tag, int* from, Outbox* outbox = nullptr) {
  MPI_Status st;
  for (int flag = 0;;) {
    if (outbox) outbox->Reap();
    MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, &st);
    if (flag) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  int n = 0;
  MPI_Get_count(&st, MPI_CHAR, &n);
  std::string text(static_cast<std::size_t>(n), '\0');
  MPI_Recv(text.data(), n, MPI_CHAR, st.MPI_SOURCE, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  if (from) *from = st.MPI_SOURCE;
  return text;
}

void Send(const std::string& text, int dest, int tag) {
  MPI_Send(text.data(), static_cast<int>(text.size()), MPI_CHAR, dest, tag, MPI_COMM_WORLD);
}

nlohmann::json PlanToJson(const JobPlan& p) {
  nlohmann::json stages = nlohmann::json::array();
  for (const StagePlan& s : p.stages)
    stages.push_back({{"train", s.train}, {"resume", s.resume}, {"args", s.args}});
  return {{"index", p.index}, {"total", p.total},     {"label", p.label},      {"dir", p.dir},
          {"stages", stages}, {"options", p.options}, {"episodes", p.episodes}};
}

JobPlan PlanFromJson(const nlohmann::json& j) {
  JobPlan p{j.at("index"),   j.at("total"),   j.at("label"), j.at("dir"), {},
            j.at("options"), j.at("episodes")};
  for (const auto& s : j.at("stages"))
    p.stages.push_back({s.at("train"), s.at("resume"), s.at("args")});
  return p;
}

// Rank 0: answers reports until every runner has been told to stop. run is null if the sweep
// could not be read (the runners are stopped all the same).
void Coordinate(SweepRun* run, int runners) {
  // From a report's arrival to the reply's send: wall-clock and this thread's CPU time.
  double busy = 0, cpu = 0;
  int messages = 0;
  Outbox outbox;
  while (runners > 0) {
    int from = 0;
    const std::string text = Receive(MPI_ANY_SOURCE, kTagReport, &from, &outbox);
    const auto t0 = Clock::now();
    const double c0 = ThreadCpuSeconds();
    const nlohmann::json report = nlohmann::json::parse(text);
    if (report.contains("job") && run)
      Record(*run, report.at("job"),
             {report.at("failed_stage"), report.at("exit_code"), report.at("error"),
              report.at("seconds")});
    if (run && !run->queue.empty()) {
      outbox.Post(PlanToJson(PlanJob(*run, run->queue.front())).dump(), from, kTagAssign);
      run->queue.pop_front();
    } else {
      outbox.Post("{}", from, kTagAssign);
      --runners;
    }
    busy += std::chrono::duration<double>(Clock::now() - t0).count();
    cpu += ThreadCpuSeconds() - c0;
    ++messages;
  }
  // What a campaign's rank 0 costs per run (the README's scaling estimate uses it).
  if (run)
    std::fprintf(stderr,
                 "tailsafe sweep --mpi: rank 0 busy %.3f s (CPU %.3f s) for %d messages (%.3f ms, "
                 "CPU %.3f ms each)\n",
                 busy, cpu, messages, 1e3 * busy / std::max(1, messages),
                 1e3 * cpu / std::max(1, messages));
}

// Ranks 1..N-1: `per_rank` runners, which take turns at MPI (one request in flight per rank).
void Work(int rank, int per_rank) {
  const std::string exe = SelfExe();
  const std::string where = " (rank " + std::to_string(rank) + ")";
  std::mutex mpi;
  const auto runner = [&] {
    std::string report = "{}";
    for (;;) {
      std::string reply;
      {
        const std::lock_guard<std::mutex> hold(mpi);
        Send(report, 0, kTagReport);
        reply = Receive(0, kTagAssign, nullptr);
      }
      const nlohmann::json j = nlohmann::json::parse(reply);
      if (!j.contains("dir")) return;
      const JobPlan plan = PlanFromJson(j);
      const JobOutcome o = Execute(exe, plan, where, true);
      report = nlohmann::json{{"job", plan.index},
                              {"failed_stage", o.failed_stage},
                              {"exit_code", o.exit_code},
                              {"error", o.error},
                              {"seconds", o.seconds}}
                   .dump();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < per_rank; ++t) pool.emplace_back(runner);
  runner();
  for (std::thread& t : pool) t.join();
}

int RunMpi(const SweepRequest& request) {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
  struct Finalizer {
    ~Finalizer() { MPI_Finalize(); }
  } finalizer;
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  const int per_rank = request.jobs > 0 ? request.jobs : 1;
  if (size < 2)
    throw UsageError(
        "tailsafe sweep --mpi: needs at least 2 MPI ranks (rank 0 hands out the runs), got 1; "
        "start it with mpirun -n N or srun -n N, N >= 2");
  if (per_rank > 1 && provided < MPI_THREAD_SERIALIZED)
    throw UsageError("tailsafe sweep --mpi: --jobs " + std::to_string(per_rank) +
                     " needs MPI_THREAD_SERIALIZED, which this MPI library does not provide");
  if (rank != 0) {
    Work(rank, per_rank);
    return 0;
  }
  std::optional<SweepRun> run;
  std::string error;
  try {
    CheckRequest(request);
    run.emplace(Prepare(request, [&](const Sweep&) {
      return std::to_string(size - 1) + " worker ranks x " + std::to_string(per_rank) +
             " in parallel";
    }));
  } catch (const UsageError& e) {
    error = e.what();
  }
  try {
    Coordinate(run ? &*run : nullptr, (size - 1) * per_rank);
  } catch (const std::exception& e) {  // the workers wait for replies: end them all
    std::fprintf(stderr, "tailsafe sweep --mpi: rank 0: %s\n", e.what());
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  if (!run) throw UsageError(error);
  return Finish(*run);
}
#endif

}  // namespace

const char* SweepFileHelp() { return kFormatHelp; }

bool SweepHasMpi() {
#ifdef TAILSAFE_MPI
  return true;
#else
  return false;
#endif
}

int RunSweep(const SweepRequest& request) {
  if (!request.mpi) {
    CheckRequest(request);
    return RunLocal(request);
  }
#ifdef TAILSAFE_MPI
  return RunMpi(request);
#else
  throw UsageError(
      "tailsafe sweep: --mpi: this tailsafe was built without MPI (install libopenmpi-dev and "
      "reconfigure: meson setup --reconfigure build -Dmpi=enabled)");
#endif
}

}  // namespace tailsafe::experiments
