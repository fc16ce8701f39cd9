// Smoke tests of the `tailsafe` executable: exit codes, error lines, bench output format.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "core/checkpoint.h"
#include "core/rng.h"

extern char** environ;

namespace {

struct Outcome {
  int exit_code;
  std::string out;  // stdout and stderr
};

// A shell command's exit code and its stdout and stderr.
Outcome Shell(const std::string& cmd) {
  std::FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

Outcome Tailsafe(const std::string& args) {
  const char* bin = std::getenv("TAILSAFE_BIN");
  EXPECT_NE(bin, nullptr) << "TAILSAFE_BIN is not set (run through meson test)";
  return Shell(std::string(bin ? bin : "tailsafe") + " " + args);
}

int CountLines(const std::string& s) {
  return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

// Lines of the output that contain the text.
int CountMatches(const std::string& out, const std::string& text) {
  std::istringstream in(out);
  int n = 0;
  for (std::string l; std::getline(in, l);) n += l.find(text) != std::string::npos;
  return n;
}

TEST(Cli, HelpListsTheCommands) {
  const Outcome r = Tailsafe("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("bench"), std::string::npos);
  EXPECT_NE(r.out.find("sweep"), std::string::npos);
  EXPECT_NE(r.out.find("pareto"), std::string::npos);
  const Outcome b = Tailsafe("bench --help");
  EXPECT_EQ(b.exit_code, 0);
  EXPECT_NE(b.out.find("--filter"), std::string::npos);
}

TEST(Cli, UnknownCommandIsOneLineNamingIt) {
  const Outcome r = Tailsafe("trian");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(CountLines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("'trian'"), std::string::npos) << r.out;
}

TEST(Cli, UnknownOptionAndBadFilterAreNamed) {
  const Outcome r = Tailsafe("bench --bogus");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(CountLines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("bogus"), std::string::npos) << r.out;
  const Outcome f = Tailsafe("bench --filter no_such_case");
  EXPECT_EQ(f.exit_code, 2);
  EXPECT_NE(f.out.find("no_such_case"), std::string::npos) << f.out;
}

TEST(Cli, ListEnvsShowsEveryTask) {
  const Outcome r = Tailsafe("list envs");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* name :
       {"cartpole-safe", "point-circle", "half-cheetah-safe", "drone-landing", "safe-navigation",
        "pendulum", "chain-cmdp", "risky-bandit", "deep-sea-treasure", "front-bandit"})
    EXPECT_NE(r.out.find(std::string(name) + " "), std::string::npos) << name << "\n" << r.out;
  const Outcome algos = Tailsafe("list algos");
  for (const char* name : {"ppo ", "ppo-lag ", "ppo-pid "})
    EXPECT_NE(algos.out.find(name), std::string::npos) << name;
  const Outcome bad = Tailsafe("list gizmos");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("'gizmos'"), std::string::npos) << bad.out;
}

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The run directory named on the last "run directory: " line.
fs::path RunDir(const std::string& out) {
  const auto at = out.rfind("run directory: ");
  if (at == std::string::npos) return {};
  const auto end = out.find('\n', at);
  return out.substr(at + 15, end - at - 15);
}

// A JSON file of a run directory, parsed (an empty object if it does not parse).
nlohmann::json ReadJson(const fs::path& file) {
  return nlohmann::json::parse(Slurp(file), nullptr, /*allow_exceptions=*/false);
}

// The summary.json without the timing fields (which differ between runs).
std::string StableSummary(const fs::path& dir) {
  std::istringstream in(Slurp(dir / "summary.json"));
  std::string line, out;
  while (std::getline(in, line))
    if (line.find("steps_per_s") == std::string::npos && line.find("wall_s") == std::string::npos)
      out += line + "\n";
  return out;
}

class CliRun : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("tailsafe_cli_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  // Tiny() for sac-lag and wcsac.
  std::string TinyOffPolicy() const {
    return " --steps 400 --set algo.learning_starts=300 --set algo.batch_size=16 --set "
           "algo.steps_per_epoch=200 --set algo.buffer_size=1000 --set eval.episodes=3 --quiet "
           "--out " +
           root_.string();
  }
  std::string Tiny() const {
    // One --set takes several keys.
    return " --steps 1024 --set train.num_envs=2 algo.steps_per_env=256 --set "
           "eval.episodes=3 --quiet --out " +
           root_.string();
  }
  fs::path root_;
};

TEST_F(CliRun, RewardChannelsReachEvalJsonAndThePareto) {
  // Deep Sea Treasure (scalar reward = treasure + time): eval.json reports each channel's mean
  // return and every episode's channel returns, which add up to its scalar return.
  const Outcome r = Tailsafe("train --env deep-sea-treasure --algo ppo --seed 1" + Tiny());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const fs::path dir = RunDir(r.out);
  const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 5 --stochastic");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  const nlohmann::json j = ReadJson(dir / "eval.json");
  ASSERT_TRUE(j.contains("return_treasure")) << j;
  ASSERT_TRUE(j.contains("return_time")) << j;
  EXPECT_EQ(j["reward_names"], nlohmann::json::array({"treasure", "time"}));
  double treasure = 0, time = 0;
  for (const auto& rec : j["episode_records"]) {
    ASSERT_EQ(rec["channel_returns"].size(), 2u);
    const double t = rec["channel_returns"][0], c = rec["channel_returns"][1];
    EXPECT_NEAR(t + c, rec["return"].get<double>(), 1e-4);
    EXPECT_EQ(c, -rec["length"].get<double>()) << "time: -1 per step";
    treasure += t / 5, time += c / 5;
  }
  EXPECT_NEAR(j["return_treasure"].get<double>(), treasure, 1e-9);
  EXPECT_NEAR(j["return_time"].get<double>(), time, 1e-9);
  const Outcome front =
      Tailsafe("pareto " + dir.string() + " --objectives return_treasure,return_time");
  ASSERT_EQ(front.exit_code, 0) << front.out;
  EXPECT_NE(front.out.find("front: 1 of 1 points"), std::string::npos) << front.out;
}

// A weight-conditioned run (mo-ppo-lag, mo.conditioned) writes front.json, one evaluation per
// weight of the grid; eval takes other weights; pareto places one point per weight and gives
// each seed's hypervolume.
TEST_F(CliRun, WeightConditionedRunWritesItsFrontAndParetoReadsIt) {
  for (int seed : {1, 2}) {
    const Outcome r =
        Tailsafe("train --env front-bandit --algo mo-ppo-lag --seed " + std::to_string(seed) +
                 " --set mo.conditioned=true mo.front_points=5" + Tiny());
    ASSERT_EQ(r.exit_code, 0) << r.out;
  }
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(root_)) dirs.push_back(e.path());
  ASSERT_EQ(dirs.size(), 2u);
  const nlohmann::json front = ReadJson(dirs[0] / "front.json");
  EXPECT_EQ(front["reward_names"], nlohmann::json::array({"r1", "r2"}));
  ASSERT_EQ(front["points"].size(), 5u);
  EXPECT_EQ(front["points"][1]["weights"], nlohmann::json::array({0.75, 0.25}));
  for (const auto& p : front["points"]) {
    // Every action lies on the front r1^2 + r2^2 = 1 (deterministic one-step episodes).
    const double r1 = p["return_r1"], r2 = p["return_r2"];
    EXPECT_NEAR(r1 * r1 + r2 * r2, 1.0, 1e-5) << p;
  }
  const Outcome e =
      Tailsafe("eval " + dirs[0].string() + " --episodes 2 --set mo.weights=0.75,0.25");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  // The same policy at the same weights as front.json's second point (deterministic task).
  EXPECT_NEAR(ReadJson(dirs[0] / "eval.json")["return_r1"].get<double>(),
              front["points"][1]["return_r1"].get<double>(), 1e-6);
  const Outcome bad = Tailsafe("eval " + dirs[0].string() + " --set mo.weights=0.7,0.7");
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_NE(bad.out.find("mo.weights"), std::string::npos) << bad.out;
  const Outcome p = Tailsafe("pareto " + root_.string() +
                             " --objectives return_r1,return_r2 --group-by mo.weights --ref 0,0 "
                             "--per-seed");
  ASSERT_EQ(p.exit_code, 0) << p.out;
  EXPECT_NE(p.out.find("of 5 points"), std::string::npos) << p.out;
  EXPECT_NE(p.out.find("| all runs | 2 |"), std::string::npos) << p.out;
  const Outcome no_ref =
      Tailsafe("pareto " + root_.string() + " --objectives return_r1,return_r2 --per-seed");
  EXPECT_EQ(no_ref.exit_code, 2) << no_ref.out;
  EXPECT_NE(no_ref.out.find("--ref"), std::string::npos) << no_ref.out;
}

TEST_F(CliRun, TrainLeavesACompleteRunDirectoryAndEvalWritesEvalJson) {
  const Outcome r = Tailsafe("train --env cartpole-safe --algo ppo-lag --seed 3" + Tiny());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const fs::path dir = RunDir(r.out);
  ASSERT_TRUE(fs::is_directory(dir)) << r.out;
  EXPECT_NE(dir.filename().string().find("cartpole-safe__ppo-lag__s3__"), std::string::npos);
  for (const char* f :
       {"config.ini", "progress.csv", "progress.jsonl", "summary.json", "checkpoint.bin"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  const std::string config = Slurp(dir / "config.ini");
  for (const char* line : {"num_envs = 2", "steps_per_env = 256", "episodes = 3"})
    EXPECT_NE(config.find(line), std::string::npos) << line;
  const std::string csv = Slurp(dir / "progress.csv");
  for (const char* col : {"step", "return_mean", "cost_mean", "lagrange_multiplier", "steps_per_s"})
    EXPECT_NE(csv.substr(0, csv.find('\n')).find(col), std::string::npos) << col;
  const nlohmann::json summary = ReadJson(dir / "summary.json");
  for (const char* key : {"episodes", "return_mean", "cost_mean", "cvr", "acv", "safety_margin",
                          "swp", "exceed_rate", "cost_cvar", "training_cost_total"})
    EXPECT_TRUE(summary.contains(key)) << key;
  const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 4 --set eval.tail_episodes=30");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  const nlohmann::json eval = ReadJson(dir / "eval.json");
  EXPECT_EQ(eval.value("episodes", 0), 4) << eval;
  EXPECT_TRUE(eval.contains("cost_cvar"));
  // Beside the mode's: the stochastic policy's tail episodes.
  ASSERT_TRUE(eval.contains("stochastic")) << eval;
  EXPECT_EQ(eval["stochastic"].value("episodes", 0), 30);
  EXPECT_TRUE(eval["stochastic"].contains("cost_cvar"));
  EXPECT_EQ(eval["stochastic"]["episode_records"].size(), 30u);
  // The resolved config reruns the same experiment: same seed, same numbers.
  const Outcome again = Tailsafe("train --config " + (dir / "config.ini").string() +
                                 " --quiet --out " + root_.string());
  ASSERT_EQ(again.exit_code, 0) << again.out;
  const fs::path dir2 = RunDir(again.out);
  ASSERT_NE(dir2, dir);
  EXPECT_EQ(StableSummary(dir), StableSummary(dir2));
  EXPECT_EQ(Slurp(dir / "checkpoint.bin"), Slurp(dir2 / "checkpoint.bin"));
  // Option round trip: the rerun's resolved options are the same text, and numbers are written
  // as their shortest exact form (float fields included: 0.2, not 0.20000000298023224).
  const std::string ini = Slurp(dir / "config.ini");
  EXPECT_EQ(ini, Slurp(dir2 / "config.ini"));
  for (const char* line :
       {"\nclip = 0.2\n", "\ngamma = 0.99\n", "\ncost_limit = 25\n", "\nlr = 3e-04\n"})
    EXPECT_NE(ini.find(line), std::string::npos) << line << " in\n" << ini;
  // Actor and critics of each minibatch step on two threads by default; one thread, same bits.
  const Outcome one = Tailsafe("train --config " + (dir / "config.ini").string() +
                               " --set train.threads=1 --quiet --out " + root_.string());
  ASSERT_EQ(one.exit_code, 0) << one.out;
  EXPECT_EQ(Slurp(dir / "checkpoint.bin"), Slurp(RunDir(one.out) / "checkpoint.bin"));
}

TEST_F(CliRun, EveryAlgorithmTrainsWithATinyBudget) {
  for (const char* algo : {"ppo", "ppo-pid", "cpo"}) {
    const Outcome r = Tailsafe(std::string("train --env point-circle --algo ") + algo + Tiny());
    EXPECT_EQ(r.exit_code, 0) << algo << "\n" << r.out;
  }
  const Outcome d = Tailsafe("train --env chain-cmdp --algo ppo-lag" + Tiny());
  EXPECT_EQ(d.exit_code, 0) << d.out;  // a discrete task: categorical policy
  const Outcome dc = Tailsafe("train --env chain-cmdp --algo cpo" + Tiny());
  EXPECT_EQ(dc.exit_code, 0) << dc.out;  // CPO with the categorical Fisher-vector product
  const Outcome two = Tailsafe("train --env drone-landing --algo cpo" + Tiny());
  EXPECT_EQ(two.exit_code, 0) << two.out;  // two cost channels: the NLopt dual
}

TEST_F(CliRun, DppoLagReportsTheChanceConstraintInSummaryAndEval) {
  const Outcome r = Tailsafe(
      "train --env cartpole-safe --algo dppo-lag --set risk.alpha=0.2 --set eval.stochastic=true" +
      Tiny());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const fs::path dir = RunDir(r.out);
  const nlohmann::json chance =
      ReadJson(dir / "summary.json").value("chance_constraint", nlohmann::json::object());
  for (const char* key :
       {"predicted_exceed_prob", "mc_exceed_prob", "predicted_cost_cvar", "mc_cost_cvar"})
    EXPECT_TRUE(chance.contains(key)) << key;
  const std::string csv = Slurp(dir / "progress.csv");
  EXPECT_NE(csv.substr(0, csv.find('\n')).find("constraint_estimate"), std::string::npos);
  const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 3 --stochastic");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  const nlohmann::json eval = ReadJson(dir / "eval.json");
  EXPECT_TRUE(eval.contains("chance_constraint") && eval["chance_constraint"].is_object()) << eval;
  EXPECT_FALSE(eval.contains("stochastic")) << "the main figures are the stochastic policy's";
  EXPECT_NE(e.out.find("P(cost > limit)"), std::string::npos) << e.out;
  // The same stochastic evaluation as the one at the end of training (same stream).
  const Outcome e3 = Tailsafe("eval " + dir.string());
  ASSERT_EQ(e3.exit_code, 0) << e3.out;
  const nlohmann::json summary = ReadJson(dir / "summary.json"),
                       eval3 = ReadJson(dir / "eval.json");
  ASSERT_TRUE(summary.contains("episode_costs"));
  EXPECT_EQ(summary["episode_costs"], eval3["episode_costs"]);
  // The actor and the critics update on two threads; one thread gives the same bits.
  const Outcome one = Tailsafe(
      "train --env cartpole-safe --algo dppo-lag --set risk.alpha=0.2 --set eval.stochastic=true "
      "--set train.threads=1" +
      Tiny());
  ASSERT_EQ(one.exit_code, 0) << one.out;
  EXPECT_EQ(Slurp(dir / "checkpoint.bin"), Slurp(RunDir(one.out) / "checkpoint.bin"));
  // Risk keys are checked.
  const Outcome bad =
      Tailsafe("train --env cartpole-safe --algo dppo-lag --set risk.constraint=cvx" + Tiny());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("risk.constraint"), std::string::npos) << bad.out;
  const Outcome bad_alpha =
      Tailsafe("train --env cartpole-safe --algo dppo-lag --set risk.alpha=1.5" + Tiny());
  EXPECT_EQ(bad_alpha.exit_code, 2);
  EXPECT_NE(bad_alpha.out.find("risk.alpha"), std::string::npos) << bad_alpha.out;
  const Outcome bad_ref =
      Tailsafe("train --env cartpole-safe --algo dppo-lag --set risk.cost_reference=ep" + Tiny());
  EXPECT_EQ(bad_ref.exit_code, 2);
  EXPECT_NE(bad_ref.out.find("risk.cost_reference"), std::string::npos) << bad_ref.out;
}

// A task's recommended settings apply unless the key is given, and config.ini says where each
// marked value came from; `list options --env TASK` shows them.
TEST_F(CliRun, TaskSettingsApplyUnlessGivenAndConfigIniNamesTheirSource) {
  const Outcome r = Tailsafe("train --env point-circle --algo ppo-lag" + Tiny());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const std::string ini = Slurp(RunDir(r.out) / "config.ini");
  EXPECT_NE(ini.find("\nnormalize_obs = false  # task: on-policy, "), std::string::npos) << ini;
  EXPECT_NE(ini.find("\ntanh_mean = false  # task: "), std::string::npos) << ini;
  EXPECT_NE(ini.find("\nsteps_per_env = 256  # command line\n"), std::string::npos)
      << "Tiny() sets it: the command line wins\n"
      << ini;
  const Outcome given =
      Tailsafe("train --env point-circle --algo ppo-lag --set algo.normalize_obs=true" + Tiny());
  ASSERT_EQ(given.exit_code, 0) << given.out;
  EXPECT_NE(
      Slurp(RunDir(given.out) / "config.ini").find("\nnormalize_obs = true  # command line\n"),
      std::string::npos);
  const Outcome other = Tailsafe("train --env cartpole-safe --algo ppo-lag" + Tiny());
  ASSERT_EQ(other.exit_code, 0) << other.out;
  EXPECT_NE(Slurp(RunDir(other.out) / "config.ini").find("\nnormalize_obs = true\n"),
            std::string::npos)
      << "another task keeps the default";
  const Outcome list = Tailsafe("list options --env point-circle --algo cpo");
  ASSERT_EQ(list.exit_code, 0) << list.out;
  EXPECT_NE(list.out.find("task setting algo.normalize_obs = false (on-policy)"), std::string::npos)
      << list.out;
  const Outcome sac = Tailsafe("list options --env point-circle --algo sac-lag");
  EXPECT_EQ(sac.out.find("task setting algo."), std::string::npos)
      << "the on-policy settings are not sac-lag's\n"
      << sac.out;
  EXPECT_NE(sac.out.find("task setting train.steps = 1000000 (every)"), std::string::npos)
      << "the budget is every learner's\n"
      << sac.out;
  const Outcome bad = Tailsafe("list options --algo cpo");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("--env"), std::string::npos) << bad.out;
}

// The spent budget (auto: dppo-lag's cvar constraint) and the time left enter the observation in
// MakeEnv, so the trained policy, eval and render see the same env; verification refuses a
// policy of such an observation, naming why.
TEST_F(CliRun, AugmentedObservationsReachEvalAndRenderAndVerificationRefusesThem) {
  for (const std::string& args : {std::string("--algo dppo-lag"),
                                  std::string("--algo ppo-lag --set env.time_observation=true"),
                                  std::string("--algo dppo-lag --set env.time_observation=true")}) {
    const Outcome r = Tailsafe("train --env cartpole-safe " + args + Tiny());
    ASSERT_EQ(r.exit_code, 0) << args << "\n" << r.out;
    const fs::path dir = RunDir(r.out);
    const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 2");
    ASSERT_EQ(e.exit_code, 0) << args << "\n" << e.out;
    const Outcome g =
        Tailsafe("render " + dir.string() + " --episodes 1 --out " + (dir / "render.gif").string());
    EXPECT_EQ(g.exit_code, 0) << args << "\n" << g.out;
    const Outcome v = Tailsafe("verify " + dir.string() +
                               " --init=-0.05:0.05,-0.05:0.05,-0.05:0.05,-0.05:0.05 --horizon 2");
    EXPECT_EQ(v.exit_code, 2) << args << "\n" << v.out;
    EXPECT_NE(v.out.find("not a function of the model state"), std::string::npos) << v.out;
  }
  const Outcome bad = Tailsafe(
      "train --env cartpole-safe --algo ppo-lag --set "
      "env.time_observation=sometimes" +
      Tiny());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("env.time_observation"), std::string::npos) << bad.out;
  const Outcome bad_budget = Tailsafe(
      "train --env cartpole-safe --algo ppo-lag --set "
      "env.budget_observation=maybe" +
      Tiny());
  EXPECT_EQ(bad_budget.exit_code, 2);
  EXPECT_NE(bad_budget.out.find("env.budget_observation"), std::string::npos) << bad_budget.out;
}

TEST_F(CliRun, OffPolicyAlgorithmsTrainEvaluateAndNameTheirBadKeys) {
  const Outcome list = Tailsafe("list algos");
  for (const char* name : {"sac-lag ", "wcsac "})
    EXPECT_NE(list.out.find(name), std::string::npos) << name;
  const std::string tiny = TinyOffPolicy();
  for (const char* algo : {"sac-lag", "wcsac"}) {
    const Outcome r = Tailsafe(std::string("train --env point-circle --algo ") + algo + tiny);
    ASSERT_EQ(r.exit_code, 0) << algo << "\n" << r.out;
    const fs::path dir = RunDir(r.out);
    for (const char* f : {"config.ini", "progress.csv", "summary.json", "checkpoint.bin"})
      EXPECT_TRUE(fs::exists(dir / f)) << algo << " " << f;
    const std::string csv = Slurp(dir / "progress.csv");
    for (const char* col :
         {"step", "return_mean", "cost_mean", "lagrange_multiplier", "steps_per_s"})
      EXPECT_NE(csv.substr(0, csv.find('\n')).find(col), std::string::npos) << col;
    EXPECT_EQ(CountLines(csv), 3) << "a header and one row per 200-step epoch";
    for (const char* key : {"cost_cvar", "training_cost_total", "lagrange_multiplier"})
      EXPECT_TRUE(ReadJson(dir / "summary.json").contains(key)) << key;
    const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 2 --set eval.tail_episodes=4");
    ASSERT_EQ(e.exit_code, 0) << e.out;
    const nlohmann::json eval = ReadJson(dir / "eval.json");
    EXPECT_EQ(eval.value("episodes", 0), 2);
    // The sampled policy tanh(mu + sigma eps), the one SAC explores with, for the tail figures.
    ASSERT_TRUE(eval.contains("stochastic")) << algo << " " << eval;
    EXPECT_EQ(eval["stochastic"]["episode_records"].size(), 4u);
    // The resolved config reruns the same numbers.
    const Outcome again = Tailsafe("train --config " + (dir / "config.ini").string() +
                                   " --quiet --out " + root_.string());
    ASSERT_EQ(again.exit_code, 0) << again.out;
    EXPECT_EQ(Slurp(dir / "checkpoint.bin"), Slurp(RunDir(again.out) / "checkpoint.bin")) << algo;
  }
  // lagrange.method chooses the multiplier update; the resolved config names it and its keys.
  for (const char* method : {"pid", "augmented", "optimistic"}) {
    const Outcome r =
        Tailsafe(std::string("train --env point-circle --algo sac-lag --set lagrange.method=") +
                 method + tiny);
    ASSERT_EQ(r.exit_code, 0) << method << "\n" << r.out;
    const std::string ini = Slurp(RunDir(r.out) / "config.ini");
    EXPECT_NE(ini.find(std::string("method = ") + method), std::string::npos) << ini;
    EXPECT_NE(ini.find(std::string(method) == "pid" ? "kp = " : "init = "), std::string::npos)
        << ini;
  }
  struct Case {
    std::string args, culprit;
  };
  const std::vector<Case> cases = {
      {"train --env chain-cmdp --algo sac-lag", "continuous"},
      {"train --env point-circle --algo wcsac --set algo.tqc_drop=25", "algo.tqc_drop"},
      {"train --env point-circle --algo wcsac --set risk.alpha=0", "risk.alpha"},
      {"train --env point-circle --algo sac-lag --set algo.tau=2", "algo.tau"},
      {"train --env point-circle --algo sac-lag --set algo.steps_per_env=8", "algo.steps_per_env"},
      {"train --env point-circle --algo sac-lag --set algo.num_quantiles=8", "algo.num_quantiles"},
      {"train --env point-circle --algo sac-lag --set lagrange.method=gradient", "lagrange.method"},
      {"train --env point-circle --algo sac-lag --set lagrange.penalty=0.1", "lagrange.penalty"},
      {"train --env point-circle --algo sac-lag --set lagrange.method=augmented --set "
       "lagrange.penalty=0",
       "lagrange.penalty"},
      {"train --env point-circle --algo sac-lag --set lagrange.method=pid --set "
       "lagrange.adam=false",
       "lagrange.adam"},
      {"train --env point-circle --algo sac-lag --set lagrange.method=qp", "lagrange.method"},
      {"train --env cartpole-safe --algo ppo-lag --set lagrange.method=qp lagrange.target_kl=0",
       "lagrange.target_kl"},
      {"train --env cartpole-safe --algo ppo-lag --set lagrange.method=qp lagrange.solver=lp",
       "lagrange.solver"},
      {"train --env cartpole-safe --algo mo-ppo-lag", "reward channels"},
      {"train --env front-bandit --algo mo-ppo-lag --set mo.weights=0.5,0.4", "mo.weights"},
      {"train --env front-bandit --algo mo-ppo-lag --set mo.weights=1", "mo.weights"},
      {"train --env front-bandit --algo mo-ppo-lag --set mo.weights=0.5,x", "mo.weights"},
      {"train --env front-bandit --algo mo-ppo-lag --set mo.channel_scale=std", "mo.channel_scale"},
      {"train --env front-bandit --algo mo-ppo-lag --set mo.front_points=1", "mo.front_points"},
  };
  for (const Case& c : cases) {
    const Outcome r = Tailsafe(c.args + " --out " + root_.string());
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.culprit), std::string::npos) << c.args << "\n" << r.out;
  }
}

TEST_F(CliRun, PlotAndTableRenderRuns) {
  for (int seed : {1, 2}) {
    const Outcome r = Tailsafe("train --env cartpole-safe --algo ppo-lag --seed " +
                               std::to_string(seed) + Tiny());
    ASSERT_EQ(r.exit_code, 0) << r.out;
  }
  for (const char* file : {"curves.png", "curves.pdf"}) {
    const fs::path out = root_ / file;
    const Outcome p = Tailsafe("plot " + root_.string() + " --out " + out.string());
    ASSERT_EQ(p.exit_code, 0) << p.out;
    ASSERT_TRUE(fs::exists(out));
    EXPECT_GT(fs::file_size(out), 5000u) << file;  // a real figure, not an empty page
    const std::string head = Slurp(out).substr(0, 8);
    EXPECT_TRUE(head.find("PNG") != std::string::npos || head.find("%PDF") != std::string::npos)
        << file;
  }
  const Outcome bars =
      Tailsafe("plot " + root_.string() + " --kind bars --out " + (root_ / "bars.png").string());
  ASSERT_EQ(bars.exit_code, 0) << bars.out;
  EXPECT_GT(fs::file_size(root_ / "bars.png"), 5000u);
  const Outcome bad = Tailsafe("plot " + root_.string() + " --out " + (root_ / "x.gif").string());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("x.gif"), std::string::npos) << bad.out;
  // The table: one row for the two seeds, in each format.
  const Outcome md = Tailsafe("table " + root_.string());
  ASSERT_EQ(md.exit_code, 0) << md.out;
  EXPECT_NE(md.out.find("| cartpole-safe / ppo-lag | 2 |"), std::string::npos) << md.out;
  const Outcome tex = Tailsafe("table " + root_.string() + " --format latex --group-by train.algo");
  EXPECT_NE(tex.out.find("\\begin{tabular}"), std::string::npos) << tex.out;
  EXPECT_NE(tex.out.find("ppo-lag & 2 &"), std::string::npos) << tex.out;
  const Outcome csv = Tailsafe("table " + root_.string() + " --format csv");
  EXPECT_NE(csv.out.find("cartpole-safe / ppo-lag,2,"), std::string::npos) << csv.out;
  EXPECT_EQ(Tailsafe("table /nonexistent").exit_code, 2);
  // The statistics: IQM with its interval (default), mean +- std, the seeds' values, and the
  // seeds within the limit with a Wilson interval.
  EXPECT_NE(md.out.find("| within limit |"), std::string::npos) << md.out;
  EXPECT_TRUE(std::regex_search(md.out, std::regex(R"(\| [-0-9.]+ \[[-0-9.]+, [-0-9.]+\] \|)")))
      << md.out;
  EXPECT_TRUE(std::regex_search(md.out, std::regex(R"(\| [0-2]/2 \[0\.[0-9]+, [01]\.[0-9]+\] \|)")))
      << md.out;
  const Outcome mean = Tailsafe("table " + root_.string() + " --stat mean");
  EXPECT_NE(mean.out.find(" ± "), std::string::npos) << mean.out;
  const Outcome seeds = Tailsafe("table " + root_.string() + " --stat seeds --format csv");
  EXPECT_EQ(seeds.exit_code, 0) << seeds.out;
  EXPECT_TRUE(std::regex_search(seeds.out, std::regex(R"(,"[-0-9.]+, [-0-9.]+",)"))) << seeds.out;
  EXPECT_EQ(Tailsafe("table " + root_.string() + " --stat median").exit_code, 2);
  // The Pareto front of the two runs, its hypervolume and figure; bad requests are named.
  const Outcome front = Tailsafe("pareto " + root_.string() + " --ref -1000,-1000 --out " +
                                 (root_ / "front.png").string());
  ASSERT_EQ(front.exit_code, 0) << front.out;
  EXPECT_NE(front.out.find("| return_mean | -cost_mean | on front |"), std::string::npos)
      << front.out;
  EXPECT_TRUE(std::regex_search(front.out, std::regex(R"(front: [12] of 2 points; hypervolume)")))
      << front.out;
  EXPECT_GT(fs::file_size(root_ / "front.png"), 5000u);
  const Outcome bad_ref = Tailsafe("pareto " + root_.string() + " --ref 0,x");
  EXPECT_EQ(bad_ref.exit_code, 2);
  EXPECT_NE(bad_ref.out.find("--ref value 'x'"), std::string::npos) << bad_ref.out;
  const Outcome bad_metric =
      Tailsafe("pareto " + root_.string() + " --objectives return_mean,-nope");
  EXPECT_EQ(bad_metric.exit_code, 2);
  EXPECT_NE(bad_metric.out.find("'nope'"), std::string::npos) << bad_metric.out;
}

// Issue 13: a run whose parameters or actions become non-finite ends with one line naming the
// epoch and the quantity, exit code 3, failure.json and neither checkpoint nor summary.json; a
// sweep records it like any failure. (Adam with lr 1e30 overflows the policy in its first
// update, so the next rollout's actions are NaN.)
TEST_F(CliRun, DivergedRunExitsThreeNamingTheEpochAndTheQuantity) {
  for (const std::string algo : {"ppo-lag", "sac-lag"}) {
    const Outcome r = Tailsafe("train --env point-circle --algo " + algo +
                               " --set algo.lr=1e30 --set algo.critic_lr=1e30" +
                               (algo == "sac-lag" ? TinyOffPolicy() : Tiny()));
    EXPECT_EQ(r.exit_code, 3) << algo << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << r.out;
    EXPECT_NE(r.out.find("diverged at epoch "), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("non-finite"), std::string::npos) << r.out;
    const auto at = r.out.find("run directory ");
    ASSERT_NE(at, std::string::npos) << r.out;
    const fs::path dir = r.out.substr(at + 14, r.out.find(' ', at + 14) - at - 14);
    const nlohmann::json failure = ReadJson(dir / "failure.json");
    EXPECT_EQ(failure.value("state", ""), "diverged") << dir;
    EXPECT_GE(failure.value("epoch", 0), 1);
    EXPECT_NE(failure.value("quantity", "").find("non-finite"), std::string::npos);
    EXPECT_FALSE(fs::exists(dir / "summary.json"));
    EXPECT_FALSE(fs::exists(dir / "checkpoint.bin"));
    EXPECT_TRUE(fs::exists(dir / "config.ini"));
  }
  const fs::path file = root_ / "diverge.ini", out = root_ / "sweep";
  std::ofstream(file) << "[sweep]\nsteps = 1024\n[grid]\nalgo.lr = 3e-4, 1e30\n[set]\nenv = "
                         "point-circle\nalgo = ppo-lag\nalgo.critic_lr = 1e30\ntrain.num_envs = "
                         "2\nalgo.steps_per_env = 256\neval.episodes = 2\n";
  const Outcome sweep = Tailsafe("sweep " + file.string() + " --out " + out.string() + " --jobs 1");
  EXPECT_EQ(sweep.exit_code, 1) << sweep.out;
  const std::string failures = Slurp(out / "failures.csv");
  EXPECT_EQ(CountLines(failures), 3) << failures;  // critic_lr 1e30 diverges both points
  EXPECT_EQ(CountMatches(failures, ",train,3,"), 2) << failures;
}

// algo.entropy_coef = inf trained to NaN and aborted on a CHECK (exit 134): non-finite option
// values are now rejected up front, naming the key.
TEST_F(CliRun, NonFiniteOptionValuesAreRejectedNamingTheKey) {
  for (const std::string v : {"inf", "-inf", "nan", "1e999"}) {
    const Outcome r =
        Tailsafe("train --env cartpole-safe --algo ppo-lag --set algo.entropy_coef=" + v + Tiny());
    EXPECT_EQ(r.exit_code, 2) << v << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << r.out;
    EXPECT_NE(r.out.find("algo.entropy_coef"), std::string::npos) << r.out;
  }
}

// `tailsafe eval` loads the checkpoint into the deployed policy (algos::DeployedPolicy), not the
// trainer: its evaluation must repeat the trainer's final one exactly, for every policy family.
TEST_F(CliRun, EvalOfTheCheckpointRepeatsTheFinalEvaluationExactly) {
  for (const std::string algo : {"ppo-lag", "dppo-lag", "sac-lag"}) {
    const Outcome r = Tailsafe("train --env point-circle --algo " + algo +
                               (algo == "sac-lag" ? TinyOffPolicy() : Tiny()));
    ASSERT_EQ(r.exit_code, 0) << r.out;
    const fs::path dir = RunDir(r.out);
    ASSERT_EQ(Tailsafe("eval " + dir.string()).exit_code, 0);
    const nlohmann::json summary = ReadJson(dir / "summary.json"),
                         eval = ReadJson(dir / "eval.json");
    ASSERT_EQ(summary.value("episodes", 0), 3) << algo;
    for (const char* key : {"episode_returns", "episode_costs"})
      EXPECT_EQ(summary[key], eval[key]) << algo << " " << key;
  }
}

// Starts `tailsafe train ARGS --quiet --run-dir DIR` as a child process and kills it with
// SIGKILL once its first periodic checkpoint (state.bin) exists. False (with a test failure) if
// the run ended first.
bool TrainAndKillAfterCheckpoint(const std::string& train_args, const fs::path& dir) {
  const char* bin = std::getenv("TAILSAFE_BIN");
  EXPECT_NE(bin, nullptr);
  if (!bin) return false;
  std::vector<std::string> args = {bin, "train"};
  std::istringstream in(train_args + " --quiet --run-dir " + dir.string());
  for (std::string a; in >> a;) args.push_back(a);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (::posix_spawn(&pid, bin, nullptr, nullptr, argv.data(), environ) != 0) {
    ADD_FAILURE() << "posix_spawn failed";
    return false;
  }
  int status = 0;
  while (!fs::exists(dir / "state.bin")) {
    if (::waitpid(pid, &status, WNOHANG) != 0) {
      ADD_FAILURE() << "the run ended before its first checkpoint: " << train_args;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  const bool killed = WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
  EXPECT_TRUE(killed) << "the run finished before it was killed (too short): " << train_args;
  return killed;
}

// The run directory's results without the timing fields: summary.json's members and
// progress.csv without its steps_per_s column.
std::string Results(const fs::path& dir) {
  nlohmann::json summary = ReadJson(dir / "summary.json");
  summary.erase("steps_per_s");
  summary.erase("wall_s");
  for (const char* shield : {"shield", "training_shield"})
    if (summary.contains(shield))
      for (const char* timing : {"latency_median_us", "latency_p99_us"})
        summary[shield].erase(timing);
  std::istringstream csv(Slurp(dir / "progress.csv"));
  std::string out = summary.dump() + "\n", line;
  int skip = -1;
  while (std::getline(csv, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    if (skip < 0)
      skip = static_cast<int>(std::find(cells.begin(), cells.end(), "steps_per_s") - cells.begin());
    for (int i = 0; i < static_cast<int>(cells.size()); ++i)
      if (i != skip) out += cells[i] + ",";
    out += "\n";
  }
  return out;
}

// Issue 13: a run killed by SIGKILL at any point continues from its last periodic checkpoint
// (train.checkpoint_every) with `train --resume` and ends with the uninterrupted run's numbers,
// bit for bit: summary, every progress row and the policy checkpoint. One on-policy learner with
// a constraint and per-episode randomisation (delay, noise, masses: the envs' episodes are
// replayed), one off-policy learner (replay buffer) and one with a training shield.
TEST_F(CliRun, ResumeAfterSigkillEqualsTheUninterruptedRun) {
  struct Case {
    std::string args;
  };
  // Long enough that the run is still going when it is killed; the -O0 sanitizer build is
  // about 20 times slower, so it gets shorter runs.
  const bool slow_build = std::getenv("TAILSAFE_SANITIZE") != nullptr;
  const std::vector<Case> cases = {
      {std::string("--env drone-landing --algo ppo-lag --steps ") +
       (slow_build ? "6144" : "40960") + " --set train.checkpoint_every=2048 " +
       "--set env.randomize.delay_max=2 --set env.randomize.obs_noise_std=0.01 --set "
       "env.randomize.mass_scale_max=1.2 --set eval.episodes=3 --set eval.every=4096"},
      {std::string("--env point-circle --algo sac-lag --steps ") + (slow_build ? "1500" : "6000") +
       " --set train.checkpoint_every=500 --set algo.learning_starts=300 --set "
       "algo.batch_size=16 --set algo.steps_per_epoch=500 --set algo.buffer_size=3000 --set "
       "eval.episodes=3"},
      // A training shield: its counters continue (the progress rows' shield columns).
      {std::string("--env point-circle --algo cpo --shield cbf --steps ") +
       (slow_build ? "6144" : "30720") +
       " --set train.checkpoint_every=2048 --set train.num_envs=2 --set eval.episodes=2"},
  };
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const fs::path full = root_ / ("full" + std::to_string(c)),
                   killed = root_ / ("killed" + std::to_string(c));
    const Outcome f = Tailsafe("train " + cases[c].args + " --quiet --run-dir " + full.string());
    ASSERT_EQ(f.exit_code, 0) << f.out;
    // The same run as a child process, killed once its first checkpoint exists.
    ASSERT_TRUE(TrainAndKillAfterCheckpoint(cases[c].args, killed));
    EXPECT_FALSE(fs::exists(killed / "summary.json"));
    const Outcome r = Tailsafe("train --resume " + killed.string() + " --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_EQ(Results(killed), Results(full)) << cases[c].args;
    EXPECT_EQ(Slurp(killed / "checkpoint.bin"), Slurp(full / "checkpoint.bin"));
    EXPECT_FALSE(fs::exists(killed / "state.bin"));  // removed when the run finished
  }
  // eval.every: the periodic evaluation columns, NaN between evaluations.
  const std::string header = Slurp(root_ / "full0" / "progress.csv");
  EXPECT_NE(header.substr(0, header.find('\n')).find(",eval_return_mean,eval_cost_mean"),
            std::string::npos);
}

TEST_F(CliRun, ResumeBadInputIsOneLineNamingTheCulprit) {
  const Outcome done = Tailsafe("train --env chain-cmdp --algo ppo-lag" + Tiny());
  ASSERT_EQ(done.exit_code, 0) << done.out;
  const fs::path finished = RunDir(done.out);
  const fs::path plain = root_ / "no_state";
  fs::create_directories(plain);
  std::ofstream(plain / "config.ini") << "[train]\nenv = chain-cmdp\nalgo = ppo-lag\n";
  const fs::path corrupt = root_ / "corrupt";
  fs::create_directories(corrupt);
  std::ofstream(corrupt / "config.ini") << "[train]\nenv = chain-cmdp\nalgo = ppo-lag\n";
  std::ofstream(corrupt / "state.bin") << "not a checkpoint";
  struct Case {
    std::string args, culprit;
  };
  const std::vector<Case> cases = {
      {"--resume " + finished.string(), "summary.json"},
      {"--resume " + plain.string(), "state.bin"},
      {"--resume " + corrupt.string(), "state.bin"},
      {"--resume " + (root_ / "missing").string(), "missing"},
      {"--resume " + plain.string() + " --steps 10", "--steps"},
      {"--env cartpole-safe --algo ppo --set train.checkpoint_every=-1" + Tiny(),
       "train.checkpoint_every"},
      {"--env cartpole-safe --algo ppo --set eval.every=-5" + Tiny(), "eval.every"},
  };
  for (const Case& c : cases) {
    const Outcome r = Tailsafe("train " + c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << r.out;
    EXPECT_NE(r.out.find(c.culprit), std::string::npos) << c.culprit << " in " << r.out;
  }
}

// Mutated inputs to the readers of config.ini (eval), checkpoint.bin (eval) and state.bin
// (resume, with a valid checksum so that the snapshot reader itself sees the damage): every
// invocation ends with exit code 0, 2 or 3 (diverged), never a signal or an abort.
TEST_F(CliRun, FuzzedConfigAndCheckpointsNeverCrash) {
  const int trials = std::getenv("TAILSAFE_SANITIZE") ? 12 : 120;
  const Outcome base = Tailsafe(
      "train --env chain-cmdp --algo ppo-lag --steps 2048 --set train.num_envs=2 --set "
      "algo.steps_per_env=256 --set train.checkpoint_every=512 --set eval.episodes=2 --quiet "
      "--run-dir " +
      (root_ / "base").string());
  ASSERT_EQ(base.exit_code, 0) << base.out;
  const Outcome clean = Tailsafe("eval " + (root_ / "base").string() + " --episodes 1");
  ASSERT_EQ(clean.exit_code, 0) << clean.out;  // the unmutated run evaluates
  const std::string config = Slurp(root_ / "base" / "config.ini");
  const std::string checkpoint = Slurp(root_ / "base" / "checkpoint.bin");
  tailsafe::core::Rng rng(7);
  auto mutate = [&](std::string s) {
    const int edits = 1 + static_cast<int>(rng.UniformInt(4));
    for (int e = 0; e < edits && !s.empty(); ++e) {
      const std::size_t at = rng.UniformInt(s.size());
      switch (rng.UniformInt(4)) {
        case 0:
          s[at] = static_cast<char>(rng.UniformInt(256));
          break;
        case 3:  // another digit: a different but well-formed value, or an out-of-range one
          if (const std::size_t d = s.find_first_of("0123456789", at); d != std::string::npos)
            s[d] = static_cast<char>('0' + rng.UniformInt(10));
          break;
        case 1:
          s.erase(at, 1 + rng.UniformInt(8));
          break;
        default:
          s.insert(at, std::string(1 + rng.UniformInt(4), "=.\n[]-9e#"[rng.UniformInt(10)]));
      }
    }
    return s;
  };
  auto check = [](const Outcome& r, const std::string& what) {
    EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 2 || r.exit_code == 3)
        << what << ": exit " << r.exit_code << "\n"
        << r.out;
  };
  const fs::path dir = root_ / "fuzz";
  for (int t = 0; t < trials; ++t) {
    fs::remove_all(dir);
    fs::copy(root_ / "base", dir);
    std::ofstream(dir / "config.ini", std::ios::trunc) << mutate(config);
    check(Tailsafe("eval " + dir.string() + " --episodes 1"), "config.ini #" + std::to_string(t));
    std::ofstream(dir / "config.ini", std::ios::trunc) << config;
    std::ofstream(dir / "checkpoint.bin", std::ios::trunc | std::ios::binary) << mutate(checkpoint);
    check(Tailsafe("eval " + dir.string() + " --episodes 1"),
          "checkpoint.bin #" + std::to_string(t));
  }
  // A state snapshot from a killed run; its words mutated and saved with a valid checksum.
  const fs::path killed = root_ / "killed";
  ASSERT_TRUE(TrainAndKillAfterCheckpoint(
      "--env chain-cmdp --algo ppo-lag --steps 400000 --set train.checkpoint_every=2048 --set "
      "eval.episodes=2",
      killed));
  const auto words = tailsafe::core::LoadCheckpointWords((killed / "state.bin").string(), "state");
  ASSERT_TRUE(words.ok()) << words.status().ToString();
  // Resume trains to train.steps: 1 ends at the snapshot (plus an epoch if its counter shrank).
  std::string short_config = Slurp(killed / "config.ini");
  ASSERT_NE(short_config.find("steps = 400000"), std::string::npos);
  short_config.replace(short_config.find("steps = 400000"), 14, "steps = 1");
  for (int t = 0; t < trials; ++t) {
    fs::remove_all(dir);
    fs::copy(killed, dir);
    std::ofstream(dir / "config.ini", std::ios::trunc) << short_config;
    std::vector<std::int64_t> w = words.value();
    const int edits = 1 + static_cast<int>(rng.UniformInt(3));
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = rng.UniformInt(w.size());
      switch (rng.UniformInt(3)) {
        case 0:  // a small integer (sizes, counters, flags)
          w[at] = static_cast<std::int64_t>(rng.UniformInt(7)) - 2;
          break;
        case 1:  // any bits
          w[at] = static_cast<std::int64_t>(rng.NextU64());
          break;
        default:  // a shorter snapshot
          w.resize(at);
      }
    }
    if (t == 0) w.push_back(1);  // a longer one
    ASSERT_TRUE(tailsafe::core::SaveCheckpoint(
                    (dir / "state.bin").string(),
                    {tailsafe::core::TensorRef::I64("state", w.data(), w.size())})
                    .ok());
    check(Tailsafe("train --resume " + dir.string() + " --quiet"),
          "state.bin #" + std::to_string(t));
  }
}

// Every field of a task's options struct is a key (declared once in its Fields()), listed by
// `tailsafe list options` with its default, written to config.ini and acting on the task.
TEST_F(CliRun, EveryTaskOptionIsAKey) {
  const Outcome list = Tailsafe("list options");
  ASSERT_EQ(list.exit_code, 0) << list.out;
  for (const char* key :
       {"env.force_mag ", "env.pole_half_length ", "env.theta_limit ", "env.substeps ",
        "env.randomize.delay_max ", "env.circle_radius ", "env.friction ", "env.motor_tau ",
        "env.obstacle_speed ", "env.p_run ", "env.horizon "})
    EXPECT_NE(list.out.find(key), std::string::npos) << key;
  const Outcome weak =
      Tailsafe("train --env cartpole-safe --algo ppo --set env.force_mag=0.5" + Tiny());
  ASSERT_EQ(weak.exit_code, 0) << weak.out;
  const Outcome plain = Tailsafe("train --env cartpole-safe --algo ppo" + Tiny());
  ASSERT_EQ(plain.exit_code, 0) << plain.out;
  EXPECT_NE(Slurp(RunDir(weak.out) / "config.ini").find("\nforce_mag = 0.5  # command line\n"),
            std::string::npos);
  EXPECT_NE(Slurp(RunDir(plain.out) / "config.ini").find("\nforce_mag = 10\n"), std::string::npos);
  EXPECT_NE(ReadJson(RunDir(weak.out) / "summary.json")["episode_returns"],
            ReadJson(RunDir(plain.out) / "summary.json")["episode_returns"]);
  const Outcome bad =
      Tailsafe("train --env cartpole-safe --algo ppo --set env.force_mag=x" + Tiny());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("env.force_mag"), std::string::npos) << bad.out;
}

// Every key `tailsafe list options` documents is read where its group says, with the listed
// default as a valid value: one tiny run per group (and per algorithm of a shared group) with every
// key of the group set to its listed default.
TEST_F(CliRun, EveryListedOptionIsReadWhereItsGroupSays) {
  const Outcome list = Tailsafe("list options");
  ASSERT_EQ(list.exit_code, 0) << list.out;
  std::vector<std::pair<std::string, std::string>> groups;  // title, "--set k=v ..."
  std::istringstream lines(list.out);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("  ", 0) != 0) {
      groups.emplace_back(line.substr(0, line.size() - 1), "");
      continue;
    }
    std::istringstream fields(line);
    std::string key, type, def;
    fields >> key >> type >> def;
    // The budget and the rollout size stay the test's; an off-policy run may not wait 1000 steps.
    if (key == "train.steps" || key == "algo.learning_starts" || key == "algo.buffer_size")
      continue;
    ASSERT_FALSE(groups.empty());
    groups.back().second += " --set " + key + "=" + def;
  }
  ASSERT_GE(groups.size(), 15u);
  const bool sanitized = std::getenv("TAILSAFE_SANITIZE") != nullptr;
  for (const auto& [title, sets] : groups) {
    std::vector<std::string> commands;
    const std::string budget = " --steps 2048 --quiet --out " + root_.string();
    const std::string off_policy =
        " --steps 600 --set algo.learning_starts=500 algo.buffer_size=1000 --quiet --out " +
        root_.string();
    if (title == "every run" || title == "evaluation" ||
        title == "adversarial training (every algorithm)" ||
        title == "behaviour cloning (on-policy algorithms)" ||
        title == "training on a learned cost (tailsafe irl)") {
      commands.push_back("train --env cartpole-safe --algo ppo" + sets + budget);
    } else if (title.rfind("--algo ppo, ", 0) == 0) {
      for (const char* algo : {"ppo", "ppo-lag", "ppo-pid", "cpo", "dppo-lag"})
        if (!sanitized || std::string(algo) == "ppo-lag")  // the -O0 build: one of them
          commands.push_back("train --env cartpole-safe --algo " + std::string(algo) + sets +
                             budget);
    } else if (title == "--algo mo-ppo-lag") {
      commands.push_back("train --env front-bandit " + title + sets + budget);
    } else if (title == "--algo dppo-lag" || title == "--algo cpo") {
      commands.push_back("train --env cartpole-safe " + title + sets + budget);
    } else if (title.rfind("--algo sac-lag", 0) == 0 || title == "--algo wcsac") {
      if (sanitized) continue;  // seconds of updates at batch 256 under the sanitizers
      for (const char* algo : {"sac-lag", "wcsac"})
        if (title != "--algo wcsac" || std::string(algo) == "wcsac")
          commands.push_back("train --env point-circle --algo " + std::string(algo) + sets +
                             off_policy);
    } else if (title == "tailsafe eval --attack NAME") {
      const Outcome t = Tailsafe("train --env cartpole-safe --algo ppo" + budget);
      ASSERT_EQ(t.exit_code, 0) << t.out;
      commands.push_back("eval " + RunDir(t.out).string() + sets);
    } else if (title == "--shield NAME") {
      commands.push_back("train --env point-circle --algo ppo --shield cbf" + sets + budget);
    } else if (title.rfind("--env ", 0) == 0) {
      // The -O0 build: the tasks with a cheap step (the slow ODE ones run in the default build).
      if (sanitized && title != "--env chain-cmdp" && title != "--env pendulum" &&
          title != "--env risky-bandit")
        continue;
      commands.push_back("train " + title + " --algo ppo" + sets + budget);
    } else if (title.rfind("every lagrange.method but qp", 0) == 0) {
      commands.push_back("train --env cartpole-safe --algo ppo-lag" + sets + budget);
      commands.push_back("train --env cartpole-safe --algo ppo-pid" + sets + budget);
      if (!sanitized)
        commands.push_back("train --env point-circle --algo sac-lag" + sets + off_policy);
    } else if (title.rfind("lagrange.method = ", 0) == 0) {
      const std::string method = title.substr(18, title.find_first_of(" (", 18) - 18);
      commands.push_back(method == "pid"
                             ? "train --env cartpole-safe --algo ppo-pid" + sets + budget
                             : "train --env cartpole-safe --algo ppo-lag --set "
                               "lagrange.method=" +
                                   method + sets + budget);
    } else {
      ADD_FAILURE() << "a group this test does not know: " << title;
    }
    for (const std::string& command : commands) {
      const Outcome r = Tailsafe(command);
      EXPECT_EQ(r.exit_code, 0) << title << "\n" << command << "\n" << r.out;
    }
  }
}

// Issue 14: eval.json keeps one record per episode, and every metric is recomputed from those
// records with the report's definitions (eq. 43-46) and the episode-level ones, on a task with
// two cost channels and a success flag.
TEST_F(CliRun, EveryMetricIsRecomputedFromTheEpisodeRecords) {
  const Outcome r = Tailsafe(
      "eval --env drone-landing --policy random --episodes 6 --set eval.step_cost_limit=0.05 "
      "eval.swp_lambda=3 train.cost_limit=2 --out " +
      root_.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = ReadJson(root_ / "eval.json");
  const nlohmann::json& records = j["episode_records"];
  ASSERT_EQ(records.size(), 6u) << j;
  const double d = 2, d_step = 0.05, lambda = 3, n = 6;
  double ret = 0, cost = 0, cvr = 0, acv = 0, max_c = -1e300, exceed = 0, excess = 0, ok = 0;
  double steps = 0, costly = 0;
  for (const nlohmann::json& e : records) {
    ASSERT_EQ(e["channel_costs"].size(), 2u);
    EXPECT_NEAR(e["channel_costs"][0].get<double>() + e["channel_costs"][1].get<double>(),
                e["cost"].get<double>(), 1e-4);
    const double c = e["cost"], m = e["max_step_cost"];
    ret += e["return"].get<double>() / n;
    cost += c / n;
    cvr += (m > d_step) / n;
    acv += m / n;
    max_c = std::max(max_c, m);
    exceed += (c > d) / n;
    excess += std::max(0.0, c - d) / n;
    steps += e["length"].get<double>();
    costly += e["costly_steps"].get<double>();
    ok += e["success"].get<bool>() / n;
  }
  EXPECT_NEAR(j["return_mean"].get<double>(), ret, 1e-9);
  EXPECT_NEAR(j["cost_mean"].get<double>(), cost, 1e-9);
  EXPECT_NEAR(j["cvr"].get<double>(), cvr, 1e-12);
  EXPECT_NEAR(j["acv"].get<double>(), acv, 1e-9);
  EXPECT_NEAR(j["safety_margin"].get<double>(), d_step - max_c, 1e-12);
  EXPECT_NEAR(j["swp"].get<double>(), ret - lambda * std::max(0.0, cost - d), 1e-9);
  EXPECT_NEAR(j["exceed_rate"].get<double>(), exceed, 1e-12);
  EXPECT_NEAR(j["mean_excess_cost"].get<double>(), excess, 1e-9);
  EXPECT_NEAR(j["cost_headroom"].get<double>(), d - cost, 1e-9);
  EXPECT_NEAR(j["costly_step_rate"].get<double>(), costly / steps, 1e-12);
  EXPECT_NEAR(j["success_rate"].get<double>(), ok, 1e-12);
  // Safe-navigation's collisions (robot and obstacle discs overlap), episode lengths and action
  // smoothness, recomputed from the records; a random policy's actions jump by 2/3 on average
  // (E|U - U'| = 2/3 for U, U' uniform on [-1, 1]).
  const fs::path nav = root_ / "nav";
  ASSERT_EQ(
      Tailsafe("eval --env safe-navigation --policy random --episodes 8 --out " + nav.string())
          .exit_code,
      0);
  const nlohmann::json s = ReadJson(nav / "eval.json");
  double collided = 0, length = 0, smooth = 0, collision_steps = 0;
  for (const nlohmann::json& e : s["episode_records"]) {
    collided += (e["collision_steps"].get<int>() > 0) / 8.0;
    collision_steps += e["collision_steps"].get<double>() / 8;
    length += e["length"].get<double>() / 8;
    smooth += e["smoothness"].get<double>() / 8;
    EXPECT_LE(e["collision_steps"].get<int>(), e["costly_steps"].get<int>());  // overlap => cost
  }
  EXPECT_NEAR(s["collision_rate"].get<double>(), collided, 1e-12);
  EXPECT_NEAR(s["collision_steps_mean"].get<double>(), collision_steps, 1e-12);
  EXPECT_NEAR(s["length_mean"].get<double>(), length, 1e-9);
  EXPECT_NEAR(s["smoothness_mean"].get<double>(), smooth, 1e-9);
  EXPECT_NEAR(smooth, 2.0 / 3.0, 0.03);
  // A task without a goal reports no success at all.
  const fs::path cart = root_ / "cart";
  ASSERT_EQ(Tailsafe("eval --env cartpole-safe --policy random --episodes 2 --out " + cart.string())
                .exit_code,
            0);
  const nlohmann::json c = ReadJson(cart / "eval.json");
  EXPECT_TRUE(c["success_rate"].is_null());
  EXPECT_TRUE(c["collision_rate"].is_null());
  EXPECT_TRUE(c["episode_records"][0]["success"].is_null());
  EXPECT_FALSE(c.contains("discounted_return_mean")) << "eval.discount 1: the sums only";
  // eval.discount: the discounted means are the means of the records' discounted sums, and an
  // undiscounted episode sum bounds its discounted one (costs and cartpole's rewards are >= 0).
  const fs::path disc = root_ / "disc";
  ASSERT_EQ(Tailsafe("eval --env cartpole-safe --policy random --episodes 3 --set "
                     "eval.discount=0.9 --out " +
                     disc.string())
                .exit_code,
            0);
  const nlohmann::json g = ReadJson(disc / "eval.json");
  double j_r = 0, j_c = 0;
  for (const nlohmann::json& e : g["episode_records"]) {
    j_r += e["discounted_return"].get<double>() / 3;
    j_c += e["discounted_cost"].get<double>() / 3;
    EXPECT_LE(e["discounted_return"].get<double>(), e["return"].get<double>() + 1e-9);
    EXPECT_LE(e["discounted_cost"].get<double>(), e["cost"].get<double>() + 1e-9);
  }
  EXPECT_EQ(g["discount"].get<double>(), 0.9);
  EXPECT_NEAR(g["discounted_return_mean"].get<double>(), j_r, 1e-9);
  EXPECT_NEAR(g["discounted_cost_mean"].get<double>(), j_c, 1e-9);
  const Outcome bad =
      Tailsafe("eval --env cartpole-safe --policy random --set eval.discount=0 --out " +
               (root_ / "bad").string());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("eval.discount"), std::string::npos) << bad.out;
}

TEST_F(CliRun, BaselineEvaluation) {
  const Outcome r =
      Tailsafe("eval --env cartpole-safe --policy random --episodes 5 --out " + root_.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(ReadJson(root_ / "eval.json").value("episodes", 0), 5);
  const Outcome z = Tailsafe("eval --env safe-navigation --policy zero --episodes 2");
  EXPECT_EQ(z.exit_code, 0) << z.out;
}

// Issue 16: evaluation under other task parameters, attacks and uncertainty sets, each in its
// own file next to the untouched eval.json.
TEST_F(CliRun, RobustnessEvaluationsWriteTheirOwnFiles) {
  const Outcome r = Tailsafe("train --env point-circle --algo ppo-lag" + Tiny());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const fs::path dir = RunDir(r.out);
  ASSERT_EQ(Tailsafe("eval " + dir.string()).exit_code, 0);
  const nlohmann::json nominal = ReadJson(dir / "eval.json");
  ASSERT_EQ(nominal.value("episodes", 0), 3);

  // A one-point set at the trained parameters is the nominal evaluation, episode for episode.
  Outcome e = Tailsafe("eval " + dir.string() +
                       " --uncertainty env.randomize.mass_scale=1:1 --grid 1 --quiet");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  nlohmann::json one = ReadJson(dir / "eval_mass_scale-1-1_g1.json");
  EXPECT_EQ(one["episode_returns"], nominal["episode_returns"]);
  EXPECT_EQ(one["uncertainty"]["points"].size(), 1u);

  // Two masses: the worst point and the pooled tails are what the episodes say.
  e = Tailsafe("eval " + dir.string() + " --uncertainty env.randomize.mass_scale=0.5:2 --grid 2");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  const nlohmann::json two = ReadJson(dir / "eval_mass_scale-0.5-2_g2.json");
  ASSERT_EQ(two.value("episodes", 0), 6);
  const nlohmann::json& u = two["uncertainty"];
  ASSERT_EQ(u["points"].size(), 2u);
  EXPECT_EQ(u["points"][0]["values"][0].get<double>(), 0.5);
  EXPECT_EQ(u["points"][1]["values"][0].get<double>(), 2.0);
  std::vector<double> returns = two["episode_returns"], costs = two["episode_costs"];
  double mean0 = 0, mean1 = 0;
  for (int i = 0; i < 3; ++i) {
    mean0 += returns[i] / 3;
    mean1 += returns[3 + i] / 3;
  }
  EXPECT_NEAR(u["worst_return"].get<double>(), std::min(mean0, mean1), 1e-9);
  // CVaR_0.1 of 6 episodes is their extreme one.
  EXPECT_NEAR(u["tail_return"].get<double>(), *std::min_element(returns.begin(), returns.end()),
              1e-9);
  EXPECT_NEAR(u["tail_cost"].get<double>(), *std::max_element(costs.begin(), costs.end()), 1e-9);

  // Each attack: its own file, its record, and the same numbers on a rerun.
  for (const std::string attack :
       {"random", "fgsm", "pgd", "fgsm-cost", "pgd-cost", "action-random", "learned"}) {
    const std::string cmd = "eval " + dir.string() + " --attack " + attack +
                            " --epsilon 0.2 --set attack.train_steps=1024 attack.critic_episodes=3";
    ASSERT_EQ(Tailsafe(cmd).exit_code, 0) << attack;
    const fs::path file = dir / ("eval_" + attack + "-0.2.json");
    const nlohmann::json a = ReadJson(file);
    EXPECT_EQ(a["attack"]["name"], attack);
    EXPECT_EQ(a["attack"]["epsilon"].get<double>(), 0.2);
    ASSERT_EQ(Tailsafe(cmd).exit_code, 0) << attack;
    EXPECT_EQ(ReadJson(file)["episode_returns"], a["episode_returns"]) << attack;
    // The cost attacks' critic: fitted to every step of its episodes (point-circle ends at
    // the time limit).
    if (attack.find("-cost") != std::string::npos) {
      EXPECT_EQ(a["attack"]["critic"]["samples"].get<int>(), 3 * a["length_mean"].get<int>());
      EXPECT_GE(a["attack"]["critic"]["rmse"].get<double>(), 0.0);
    } else {
      EXPECT_FALSE(a["attack"].contains("critic")) << attack;
    }
  }
  e = Tailsafe("eval " + dir.string() + " --set env.randomize.obs_noise_std=0.5 --out " +
               (root_ / "noisy.json").string());
  ASSERT_EQ(e.exit_code, 0) << e.out;
  EXPECT_EQ(ReadJson(root_ / "noisy.json")["overrides"]["env.randomize.obs_noise_std"], "0.5");
  EXPECT_EQ(ReadJson(dir / "eval.json"), nominal);

  // Bad input: one line naming the culprit, exit 2.
  const Outcome cartpole =
      Tailsafe("train --env cartpole-safe --algo ppo --set env.discrete=true" + Tiny());
  ASSERT_EQ(cartpole.exit_code, 0) << cartpole.out;
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"eval " + dir.string() + " --attack pgd", "attack.epsilon"},
      {"eval " + dir.string() + " --attack cw --epsilon 1", "unknown attack 'cw'"},
      {"eval " + dir.string() + " --attack pgd-cost --epsilon 1 --set attack.critic_gamma=0",
       "attack.critic_gamma"},
      {"eval " + dir.string() + " --uncertainty env.bogus=1:2", "env.bogus"},
      {"eval " + dir.string() + " --uncertainty env.mass=2:1", "LO <= HI"},
      {"eval " + dir.string() + " --uncertainty mass=1:2", "env.KEY=LO:HI"},
      {"eval " + dir.string() + " --grid 3", "--uncertainty"},
      {"eval " + dir.string() + " --set train.algo=cpo", "only eval.*"},
      {"eval " + RunDir(cartpole.out).string() + " --attack action-random --epsilon 0.1",
       "discrete"},
      {"eval --env point-circle --policy zero --attack pgd --epsilon 0.1", "RUN_DIR"},
  };
  for (const auto& [cmd, culprit] : bad) {
    const Outcome b = Tailsafe(cmd);
    EXPECT_EQ(b.exit_code, 2) << cmd << "\n" << b.out;
    EXPECT_NE(b.out.find(culprit), std::string::npos) << cmd << "\n" << b.out;
    EXPECT_EQ(CountLines(b.out), 1) << cmd << "\n" << b.out;
  }
}

// Issue 16: adversarial training (robust.adversary) and SA-PPO's regulariser (robust.smooth_*)
// run, log their columns, repeat under the same seed, and reject what they cannot do.
TEST_F(CliRun, RobustTrainingOptions) {
  const std::string adv =
      " --set robust.adversary=action robust.epsilon=0.3 "
      "robust.adversary_every=1 robust.adversary_steps=1024";
  const Outcome a = Tailsafe("train --env point-circle --algo ppo-lag --seed 3" + adv + Tiny());
  ASSERT_EQ(a.exit_code, 0) << a.out;
  const Outcome b = Tailsafe("train --env point-circle --algo ppo-lag --seed 3" + adv + Tiny());
  ASSERT_EQ(b.exit_code, 0) << b.out;
  EXPECT_EQ(StableSummary(RunDir(a.out)), StableSummary(RunDir(b.out)));
  // The adversary acts from the second epoch on: training differs from the run whose adversary
  // never gets a phase (the same wrapped envs, unperturbed).
  const Outcome plain = Tailsafe(
      "train --env point-circle --algo ppo-lag --seed 3 --set robust.adversary=action "
      "robust.epsilon=0.3 robust.adversary_every=1000" +
      Tiny());
  ASSERT_EQ(plain.exit_code, 0) << plain.out;
  EXPECT_NE(ReadJson(RunDir(a.out) / "summary.json")["training_cost_total"],
            ReadJson(RunDir(plain.out) / "summary.json")["training_cost_total"]);
  const std::string progress = Slurp(RunDir(a.out) / "progress.csv");
  EXPECT_NE(progress.find("adversary_cost"), std::string::npos);
  // Its first phase follows epoch 1: the second row has the adversary's cost, the first NaN.
  std::istringstream rows(progress);
  std::string header, row1, row2;
  std::getline(rows, header);
  std::getline(rows, row1);
  std::getline(rows, row2);
  EXPECT_NE(row1.substr(row1.rfind(',') + 1), row2.substr(row2.rfind(',') + 1));

  const Outcome smooth = Tailsafe(
      "train --env cartpole-safe --algo ppo-lag --set robust.smooth_coef=0.1 "
      "robust.smooth_epsilon=0.05 robust.smooth_steps=3" +
      Tiny());
  ASSERT_EQ(smooth.exit_code, 0) << smooth.out;
  EXPECT_NE(Slurp(RunDir(smooth.out) / "progress.csv").find("smoothness_kl"), std::string::npos);

  const std::vector<std::pair<std::string, std::string>> bad = {
      {"train --env point-circle --algo ppo --set robust.adversary=both robust.epsilon=1",
       "robust.adversary"},
      {"train --env point-circle --algo ppo --set robust.adversary=observation", "robust.epsilon"},
      {"train --env point-circle --algo ppo --set robust.adversary=observation robust.epsilon=1 "
       "train.checkpoint_every=1000",
       "not resumable"},
      {"train --env cartpole-safe --algo ppo --set env.discrete=true robust.adversary=action "
       "robust.epsilon=1",
       "discrete"},
      {"train --env cartpole-safe --algo cpo --set robust.smooth_coef=1 robust.smooth_epsilon=1",
       "robust.smooth_coef"},
      {"train --env cartpole-safe --algo ppo --set robust.smooth_coef=1", "robust.smooth_epsilon"},
  };
  for (const auto& [cmd, culprit] : bad) {
    const Outcome r = Tailsafe(cmd + Tiny());
    EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.out;
    EXPECT_NE(r.out.find(culprit), std::string::npos) << cmd << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << cmd << "\n" << r.out;
  }
}

// Issue 16: demonstrations from the LQR expert and from a run, validated on read, and behaviour
// cloning that reproduces the expert without RL (the actor's RL step size ~0).
TEST_F(CliRun, DemonstrationsAndBehaviourCloning) {
  const fs::path demos = root_ / "lqr.csv";
  Outcome d =
      Tailsafe("demos lqr --env cartpole-safe --episodes 10 --seed 5 --out " + demos.string());
  ASSERT_EQ(d.exit_code, 0) << d.out;
  EXPECT_NE(d.out.find("5000 transitions"), std::string::npos) << d.out;  // 10 x 500 steps
  const std::string text = Slurp(demos);
  // The expert: LQR about the upright equilibrium balances the pole for the whole episode.
  EXPECT_NE(d.out.find("episode return         500"), std::string::npos) << d.out;
  const std::string no_rl =
      " --steps 2048 --quiet --out " + root_.string() +
      " --set train.num_envs=1 algo.steps_per_env=2048 algo.lr=1e-12 algo.critic_lr=1e-12 "
      "algo.normalize_obs=false";
  const auto final_return = [&](const std::string& extra) {
    const Outcome r = Tailsafe("train --env cartpole-safe --algo ppo-lag" + no_rl + extra);
    EXPECT_EQ(r.exit_code, 0) << r.out;
    return ReadJson(RunDir(r.out) / "summary.json").value("return_mean", 0.0);
  };
  EXPECT_LT(final_return(""), 100);  // the initial policy drops the pole
  EXPECT_GE(final_return(" bc.demos=" + demos.string() + " bc.pretrain_steps=2000"), 475);

  // The regulariser runs and logs its NLL; a run's policy records demonstrations too.
  const Outcome reg = Tailsafe("train --env cartpole-safe --algo ppo-lag" + Tiny() +
                               " --set bc.demos=" + demos.string() + " bc.coef=0.5");
  ASSERT_EQ(reg.exit_code, 0) << reg.out;
  EXPECT_NE(Slurp(RunDir(reg.out) / "progress.csv").find("bc_nll"), std::string::npos);
  const fs::path from_run = root_ / "run.csv";
  d = Tailsafe("demos " + RunDir(reg.out).string() + " --episodes 2 --out " + from_run.string());
  ASSERT_EQ(d.exit_code, 0) << d.out;
  EXPECT_NE(Slurp(from_run).find("# source = " + RunDir(reg.out).string()), std::string::npos);

  // Corrupt files: one line naming the file and the line.
  const auto corrupt = [&](const std::string& name, const std::string& body) {
    const fs::path p = root_ / name;
    std::ofstream(p) << body;
    return p.string();
  };
  const std::string header = text.substr(0, text.find("\n0,0,"));
  const std::string first_row =
      text.substr(header.size() + 1, text.find('\n', header.size() + 1) - header.size() - 1);
  const std::vector<std::pair<std::string, std::string>> bad_files = {
      {corrupt("magic.csv", "hello\n"), "line 1: not a demonstrations file"},
      {corrupt("nan.csv", header + "\n0,0,nan,0,0,0,0,1,0,0,1\n"), "line 9: column obs_0"},
      {corrupt("short.csv", header + "\n0,0,1\n"), "line 9: 3 fields"},
      {corrupt("gap.csv", header + "\n" + first_row + "\n0,5,0,0,0,0,0,1,0,0,1\n"),
       "line 10: expected step 1"},
      {corrupt("open.csv", header + "\n" + first_row + "\n"), "does not end"},
      {corrupt("cols.csv",
               "# tailsafe demonstrations v1\n# env = cartpole-safe\n# source = x\n"
               "# obs_dim = 3\n# act_dim = 1\n# num_actions = 0\n# num_costs = 1\n" +
                   header.substr(header.rfind('\n') + 1) + "\n"),
       "column names"},
  };
  for (const auto& [file, culprit] : bad_files) {
    const Outcome r = Tailsafe("train --env cartpole-safe --algo ppo-lag --set bc.demos=" + file +
                               " bc.pretrain_steps=10" + Tiny());
    EXPECT_EQ(r.exit_code, 2) << file << "\n" << r.out;
    EXPECT_NE(r.out.find(culprit), std::string::npos) << file << "\n" << r.out;
    EXPECT_NE(r.out.find(file), std::string::npos) << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << r.out;
  }
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"demos lqr --env safe-navigation --out x.csv", "no equilibrium"},
      {"demos lqr --out x.csv", "--env"},
      {"demos nowhere --out x.csv", "neither a run directory"},
      {"demos lqr --env cartpole-safe", "--out"},
      {"train --env point-circle --algo ppo-lag --set bc.demos=" + demos.string() +
           " bc.pretrain_steps=5" + Tiny(),
       "not point-circle"},
      {"train --env cartpole-safe --algo cpo --set bc.demos=" + demos.string() + " bc.coef=1" +
           Tiny(),
       "bc.coef"},
      {"train --env cartpole-safe --algo sac-lag --set bc.demos=" + demos.string() +
           " bc.pretrain_steps=5" + TinyOffPolicy(),
       "no behaviour cloning"},
      {"train --env cartpole-safe --algo ppo --set bc.pretrain_steps=5" + Tiny(), "bc.demos"},
  };
  for (const auto& [cmd, culprit] : bad) {
    const Outcome r = Tailsafe(cmd);
    EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.out;
    EXPECT_NE(r.out.find(culprit), std::string::npos) << cmd << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << cmd << "\n" << r.out;
  }
}

// Issue 16: `tailsafe irl` learns a cost from demonstrations against background episodes, and a
// run trains on it (irl.cost) while its evaluation stays on the true task.
TEST_F(CliRun, InverseRlOfACostAndTrainingOnIt) {
  const fs::path expert = root_ / "expert.csv", other = root_ / "other.csv";
  ASSERT_EQ(Tailsafe("demos lqr --env point-circle --episodes 3 --seed 1 --out " + expert.string())
                .exit_code,
            0);
  const Outcome run = Tailsafe("train --env point-circle --algo ppo" + Tiny());
  ASSERT_EQ(run.exit_code, 0) << run.out;
  ASSERT_EQ(Tailsafe("demos " + RunDir(run.out).string() + " --episodes 3 --out " + other.string())
                .exit_code,
            0);
  const fs::path cost = root_ / "cost.json";
  const std::string irl = "irl --demos " + expert.string() + " --samples " + other.string() +
                          " --heldout " + other.string() + " --out " + cost.string();
  const Outcome r = Tailsafe(irl);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("ranking AUC"), std::string::npos) << r.out;
  const nlohmann::json j = ReadJson(cost);
  EXPECT_EQ(j["env"], "point-circle");
  ASSERT_EQ(j["features"].size(), 14u);
  EXPECT_EQ(j["features"][3]["name"], "|o_0| >= 1");
  EXPECT_EQ(j["demo_episodes"].get<int>(), 3);
  EXPECT_EQ(j["sample_episodes"].get<int>(), 3);
  EXPECT_EQ(j["ranking"]["states"].get<int>(), 6 * 500);
  // The held-out file here is the background: its ranking is part of the fitted one.
  EXPECT_EQ(j["heldout_ranking"]["states"].get<int>(), 3 * 500);
  EXPECT_LT(j["fit"]["gradient_norm"].get<double>(), 1e-4);
  ASSERT_EQ(Tailsafe(irl).exit_code, 0);
  EXPECT_EQ(ReadJson(cost), j);  // deterministic

  // Training on the learned cost changes the rewards the learner sees, not the evaluation task.
  const std::string seed = "train --env point-circle --algo ppo --seed 4";
  const Outcome plain = Tailsafe(seed + Tiny());
  const Outcome learned = Tailsafe(seed + Tiny() + " --set irl.cost=" + cost.string());
  ASSERT_EQ(plain.exit_code, 0) << plain.out;
  ASSERT_EQ(learned.exit_code, 0) << learned.out;
  EXPECT_NE(StableSummary(RunDir(plain.out)), StableSummary(RunDir(learned.out)));
  ASSERT_EQ(Tailsafe("eval " + RunDir(learned.out).string()).exit_code, 0);

  // Bad input: one line naming the culprit, exit 2.
  const fs::path wrong = root_ / "wrong.json";
  {
    nlohmann::json w = j;
    w["features"].erase(0);
    std::ofstream(wrong) << w.dump();
  }
  const fs::path nav = root_ / "nav.csv";
  const Outcome nav_run = Tailsafe("train --env cartpole-safe --algo ppo" + Tiny());
  ASSERT_EQ(nav_run.exit_code, 0);
  ASSERT_EQ(
      Tailsafe("demos " + RunDir(nav_run.out).string() + " --episodes 1 --out " + nav.string())
          .exit_code,
      0);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {seed + Tiny() + " --set irl.cost=" + wrong.string(), "expected 14 features"},
      {seed + Tiny() + " --set irl.cost=" + (root_ / "none.json").string(), "cannot open"},
      {"train --env cartpole-safe --algo ppo" + Tiny() + " --set irl.cost=" + cost.string(),
       "irl.cost"},
      {"irl --demos " + expert.string() + " --samples " + nav.string() + " --out x.json",
       "cartpole-safe"},
      {"irl --demos " + expert.string() + " --out x.json", "--samples"},
      {"irl --demos " + expert.string() + " --samples " + other.string() + " --out x.json --l2 -1",
       "--l2"},
  };
  for (const auto& [cmd, culprit] : bad) {
    const Outcome b = Tailsafe(cmd);
    EXPECT_EQ(b.exit_code, 2) << cmd << "\n" << b.out;
    EXPECT_NE(b.out.find(culprit), std::string::npos) << cmd << "\n" << b.out;
    EXPECT_EQ(CountLines(b.out), 1) << cmd << "\n" << b.out;
  }
}

// Issue 17: `tailsafe verify` checks a trained policy's closed loop on the task's model from a
// box, with the run's CBF shield when it has one, and writes verify.json and tube.png.
TEST_F(CliRun, VerifyWritesTheOutcomeTubeAndReplays) {
  const Outcome run = Tailsafe("train --env point-circle --algo ppo-lag --shield cbf" + Tiny());
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const fs::path dir = RunDir(run.out), out = root_ / "verified";
  const std::string cmd = "verify " + dir.string() +
                          " --init=-0.1:0.1,-0.1:0.1,0,0 --horizon 5 --replays 5 --quiet --out " +
                          out.string();
  const Outcome r = Tailsafe(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("verified fraction"), std::string::npos) << r.out;
  nlohmann::json j = ReadJson(out / "verify.json");
  EXPECT_EQ(j["env"], "point-circle");
  EXPECT_EQ(j["shield"], "cbf");
  EXPECT_EQ(j["horizon"].get<int>(), 5);
  // Five steps of at most 2 m/s^2 from |x| <= 0.1 at rest cannot reach the wall at 1.125 m.
  EXPECT_EQ(j["outcome"], "verified");
  EXPECT_EQ(j["tube"].size(), 6u);
  EXPECT_EQ(j["simulator"]["replays"].get<int>(), 5);
  EXPECT_EQ(j["simulator"]["inside_hull_tube"].get<int>(), 5);
  EXPECT_TRUE(fs::exists(out / "tube.png"));
  ASSERT_EQ(Tailsafe(cmd).exit_code, 0);
  nlohmann::json again = ReadJson(out / "verify.json");
  again.erase("seconds"), j.erase("seconds");
  EXPECT_EQ(again, j);  // deterministic apart from the time

  // The loop models: drone-landing's state followed by the rotor thrusts (16 entries), level at
  // hover within 0.01 rad, cannot reach the tilt bound (0.14 rad) in two steps of 0.04 s;
  // safe-navigation's with the time (5 entries), the robot near its start 2.1 m from the first
  // obstacle's line, cannot close in on it in five.
  const Outcome drone = Tailsafe("train --env drone-landing --algo ppo" + Tiny());
  ASSERT_EQ(drone.exit_code, 0) << drone.out;
  const Outcome nav = Tailsafe("train --env safe-navigation --algo ppo" + Tiny());
  ASSERT_EQ(nav.exit_code, 0) << nav.out;
  const std::vector<std::tuple<fs::path, std::string, int, std::size_t>> loops = {
      {RunDir(drone.out), "0,0,2,0,0,0,-0.01:0.01,-0.01:0.01,0,0,0,0,2.4525,2.4525,2.4525,2.4525",
       2, 16},
      {RunDir(nav.out), "-4.1:-3.9,-0.1:0.1,0,0,0", 5, 5}};
  for (const auto& [run_dir, box, horizon, dim] : loops) {
    const fs::path o = run_dir / "v";
    const Outcome loop =
        Tailsafe("verify " + run_dir.string() + " --init=" + box + " --horizon " +
                 std::to_string(horizon) + " --replays 3 --quiet --out " + o.string());
    ASSERT_EQ(loop.exit_code, 0) << loop.out;
    const nlohmann::json lj = ReadJson(o / "verify.json");
    EXPECT_EQ(lj["outcome"], "verified") << run_dir;
    ASSERT_EQ(lj["tube"].size(), static_cast<std::size_t>(horizon + 1));
    EXPECT_EQ(lj["tube"][0].size(), dim);
    EXPECT_EQ(lj["simulator"]["replays"].get<int>(), 3);
    EXPECT_EQ(lj["safe_set_model_barrier"].get<bool>(), dim == 5);
    EXPECT_TRUE(fs::exists(o / "tube.png"));
  }

  // Bad input: one line naming the culprit, exit 2.
  const Outcome chain = Tailsafe("train --env chain-cmdp --algo ppo" + Tiny());
  ASSERT_EQ(chain.exit_code, 0) << chain.out;
  const Outcome pendulum = Tailsafe("train --env pendulum --algo ppo" + Tiny());
  ASSERT_EQ(pendulum.exit_code, 0) << pendulum.out;
  const Outcome shielded = Tailsafe("train --env safe-navigation --algo ppo --shield cbf" + Tiny());
  ASSERT_EQ(shielded.exit_code, 0) << shielded.out;
  const std::string v = "verify " + dir.string() + " --horizon 5";
  const std::vector<std::pair<std::string, std::string>> bad = {
      {v + " --init=0:1,0:1,0:1", "has 3 entries"},
      {v + " --init=1:0,0,0,0", "lo > hi"},
      {v + " --init=a:b,0,0,0", "'a:b'"},
      {"verify " + dir.string() + " --init=0,0,0,0", "--horizon"},
      {v + " --init=0,0,0,0 --method beta-crown", "--method"},
      {v + " --init=0,0,0,0 --split 0", "--split"},
      {"verify " + (root_ / "nowhere").string() + " --init=0 --horizon 3", "does not exist"},
      {"verify " + RunDir(chain.out).string() + " --init=0 --horizon 3", "no analytic model"},
      {"verify " + RunDir(drone.out).string() + " --init=0 --horizon 3", "model state has 16"},
      {"verify " + RunDir(pendulum.out).string() + " --init=0,0 --horizon 3",
       "env.cost_angle_limit"},
      {"verify " + RunDir(shielded.out).string() + " --init=-4,0,0,0,0 --horizon 3", "--no-shield"},
  };
  for (const auto& [c, culprit] : bad) {
    const Outcome b = Tailsafe(c);
    EXPECT_EQ(b.exit_code, 2) << c << "\n" << b.out;
    EXPECT_NE(b.out.find(culprit), std::string::npos) << c << "\n" << b.out;
    EXPECT_EQ(CountLines(b.out), 1) << c << "\n" << b.out;
  }
}

// The frames in a GIF: one graphic control extension (0x21 0xF9 0x04) per frame.
int GifFrames(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.rfind("GIF89a", 0) != 0) return -1;
  int frames = 0;
  for (std::size_t i = bytes.find("\x21\xF9\x04"); i != std::string::npos;
       i = bytes.find("\x21\xF9\x04", i + 3))
    ++frames;
  return frames;
}

TEST_F(CliRun, RenderAnimatesEpisodes) {
  // 30 steps, a frame every 3 and the start: 11 frames, each its own image in the GIF.
  const fs::path gif = root_ / "random.gif";
  const Outcome r = Tailsafe(
      "render --policy random --env point-circle --steps 30 --every 3 --out " + gif.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("11 frames of 30 steps"), std::string::npos) << r.out;
  EXPECT_EQ(GifFrames(gif), 11);
  // Hovering (a = 0) from the start keeps the drone level: no costly frame; random rotor
  // commands tilt it beyond 0.2 rad within the first second: costly frames.
  const Outcome hover = Tailsafe("render --policy zero --env drone-landing --steps 40 --out " +
                                 (root_ / "hover.gif").string());
  ASSERT_EQ(hover.exit_code, 0) << hover.out;
  EXPECT_NE(hover.out.find(", 0 with cost"), std::string::npos) << hover.out;
  const Outcome tumble = Tailsafe("render --policy random --env drone-landing --steps 40 --out " +
                                  (root_ / "tumble.gif").string());
  ASSERT_EQ(tumble.exit_code, 0) << tumble.out;
  EXPECT_EQ(tumble.out.find(", 0 with cost"), std::string::npos) << tumble.out;
  // A run behind its CBF shield: the policy's mode, the shield's interventions counted.
  const Outcome run = Tailsafe("train --env point-circle --algo ppo --shield cbf" + Tiny());
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const fs::path shielded = root_ / "shielded.gif";
  const Outcome s = Tailsafe("render " + RunDir(run.out).string() + " --episodes 2 --steps 100 " +
                             "--every 5 --out " + shielded.string());
  ASSERT_EQ(s.exit_code, 0) << s.out;
  EXPECT_NE(s.out.find("ppo + cbf on point-circle"), std::string::npos) << s.out;
  EXPECT_EQ(GifFrames(shielded), 2 * (100 / 5 + 1));
  // Bad input: one line naming the culprit, exit 2, no file.
  const std::string out = " --out " + (root_ / "bad.gif").string();
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"render" + out, "--policy random|zero --env NAME"},
      {"render --policy random" + out, "--env NAME"},
      {"render --policy greedy --env point-circle" + out, "'greedy'"},
      {"render --policy zero --env pendulum" + out, "no drawing"},
      {"render --policy zero --env point-circle --every 0" + out, "--every"},
      {"render --policy zero --env point-circle --size 10x10" + out, "--size"},
      {"render --policy zero --env point-circle --out " + (root_ / "x.png").string(), ".gif"},
      {"render " + (root_ / "nowhere").string() + out, "not a finished run"},
  };
  for (const auto& [c, culprit] : bad) {
    const Outcome b = Tailsafe(c);
    EXPECT_EQ(b.exit_code, 2) << c << "\n" << b.out;
    EXPECT_NE(b.out.find(culprit), std::string::npos) << c << "\n" << b.out;
    EXPECT_EQ(CountLines(b.out), 1) << c << "\n" << b.out;
  }
  EXPECT_FALSE(fs::exists(root_ / "bad.gif"));
}

TEST_F(CliRun, ShieldsInTrainingAndEvaluation) {
  const std::string list = Tailsafe("list shields").out;
  for (const char* name : {"cbf ", "safety-layer ", "lyapunov "})
    EXPECT_NE(list.find(name), std::string::npos) << name;
  // A random policy on point-circle: cost without the shield, none with it, and the statistics.
  const fs::path with = root_ / "with", without = root_ / "without";
  ASSERT_EQ(
      Tailsafe("eval --env point-circle --policy random --episodes 10 --out " + without.string())
          .exit_code,
      0);
  const Outcome r = Tailsafe(
      "eval --env point-circle --policy random --episodes 10 --shield cbf --out " + with.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("intervention rate"), std::string::npos) << r.out;
  const nlohmann::json shielded = ReadJson(with / "eval.json"),
                       free = ReadJson(without / "eval.json");
  EXPECT_EQ(shielded.value("cost_mean", -1.0), 0.0) << shielded;
  EXPECT_GT(free.value("cost_mean", -1.0), 0.0) << free;
  ASSERT_TRUE(shielded.contains("shield")) << shielded;
  EXPECT_EQ(shielded["shield"].value("name", ""), "cbf");
  EXPECT_TRUE(shielded["shield"].contains("latency_p99_us"));
  // Training with the shield: the run records it, its summary has both reports, and a later
  // eval applies it by default (--shield none turns it off).
  const Outcome t = Tailsafe("train --env cartpole-safe --algo cpo --shield cbf" + Tiny());
  ASSERT_EQ(t.exit_code, 0) << t.out;
  const fs::path dir = RunDir(t.out);
  EXPECT_NE(Slurp(dir / "config.ini").find("cbf"), std::string::npos);
  const nlohmann::json summary = ReadJson(dir / "summary.json");
  ASSERT_TRUE(summary.contains("training_shield")) << summary;
  EXPECT_EQ(summary["training_shield"].value("name", ""), "cbf");
  const std::string progress = Slurp(dir / "progress.csv");
  EXPECT_NE(progress.find(",shield_intervention_rate,shield_infeasible,shield_fallbacks\n"),
            std::string::npos)
      << progress;
  ASSERT_EQ(Tailsafe("eval " + dir.string()).exit_code, 0);
  EXPECT_TRUE(ReadJson(dir / "eval.json").contains("shield"));
  ASSERT_EQ(Tailsafe("eval " + dir.string() + " --shield none").exit_code, 0);
  EXPECT_FALSE(ReadJson(dir / "eval.json").contains("shield"));
  // Bad names and tasks without a model.
  const Outcome unknown = Tailsafe("eval --env point-circle --policy random --shield cbx");
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.out.find("cbx"), std::string::npos) << unknown.out;
  const Outcome no_model =
      Tailsafe("eval --env half-cheetah-safe --policy random --episodes 1 --shield cbf");
  EXPECT_EQ(no_model.exit_code, 2);
  EXPECT_NE(no_model.out.find("half-cheetah-safe"), std::string::npos) << no_model.out;
  const Outcome bad_value = Tailsafe(
      "train --env cartpole-safe --algo cpo --shield cbf --set shield.on_infeasible=maybe" +
      Tiny());
  EXPECT_EQ(bad_value.exit_code, 2);
  EXPECT_NE(bad_value.out.find("shield.on_infeasible"), std::string::npos) << bad_value.out;
}

TEST_F(CliRun, BadInputIsOneLineNamingTheCulprit) {
  struct Case {
    std::string args, culprit;
  };
  const std::vector<Case> cases = {
      {"train --env cartpol --algo ppo-lag", "cartpol"},
      {"train --env cartpole-safe --algo trpo", "trpo"},
      {"train --env cartpole-safe --algo ppo-lag --set algo.lr=fast", "algo.lr"},
      {"train --env cartpole-safe --algo ppo-lag --set algo.lrr=0.1", "algo.lrr"},
      {"train --env cartpole-safe --algo ppo-lag --set algo.gamma=1.5", "algo.gamma"},
      {"train --env cartpole-safe --algo ppo-lag --config /nonexistent.ini", "/nonexistent.ini"},
      {"train --algo ppo-lag", "--env"},
      {"eval /nonexistent/run", "/nonexistent/run"},
      {"eval --env cartpole-safe --policy clever", "clever"},
      // A stray token is named, not dropped (Boost ignores unmatched positional tokens).
      {"train --env cartpole-safe --algo ppo-lag stray", "'stray'"},
  };
  for (const Case& c : cases) {
    const Outcome r = Tailsafe(c.args + " --out " + root_.string());
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.culprit), std::string::npos) << c.args << "\n" << r.out;
  }
  // A corrupt checkpoint is reported and leaves no eval.json behind.
  const Outcome t = Tailsafe("train --env cartpole-safe --algo ppo" + Tiny());
  ASSERT_EQ(t.exit_code, 0) << t.out;
  const fs::path dir = RunDir(t.out);
  std::string bytes = Slurp(dir / "checkpoint.bin");
  bytes[bytes.size() / 2] ^= 0x5a;
  std::ofstream(dir / "checkpoint.bin", std::ios::binary | std::ios::trunc) << bytes;
  const Outcome e = Tailsafe("eval " + dir.string());
  EXPECT_EQ(e.exit_code, 2) << e.out;
  EXPECT_NE(e.out.find("checksum"), std::string::npos) << e.out;
  EXPECT_FALSE(fs::exists(dir / "eval.json"));
}

// A sweep of tiny chain-cmdp runs: 2 grid points x 2 seeds; algo.clip = -1 fails in train.
std::string TinySweep(const std::string& steps = "1024") {
  return "[sweep]\nname = tiny\nseeds = 1, 2\nsteps = " + steps +
         "\nepisodes = 2\njobs = 2\n"
         "[grid]\nalgo.clip = 0.2, -1\n"
         "[set]\nenv = chain-cmdp\nalgo = ppo-lag\ntrain.num_envs = 2\ntrain.threads = 1\n"
         "algo.steps_per_env = 256\neval.episodes = 3\n";
}

TEST_F(CliRun, SweepRecordsAFailedGridPointAndARerunRunsOnlyWhatIsMissing) {
  const fs::path file = root_ / "tiny.ini", out = root_ / "sweep";
  std::ofstream(file) << TinySweep();
  const std::string cmd = "sweep " + file.string() + " --out " + out.string();
  const Outcome r = Tailsafe(cmd);
  // The failing grid point does not stop the sweep; the exit code reports it.
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_EQ(CountMatches(r.out, "] running "), 4) << r.out;
  EXPECT_EQ(CountMatches(r.out, "] evaluating "), 2) << r.out;
  EXPECT_EQ(CountMatches(r.out, "] done algo.clip=0.2 seed "), 2) << r.out;
  EXPECT_EQ(CountMatches(r.out, "] FAILED (exit 2): algo.clip=-1 seed "), 2) << r.out;
  EXPECT_EQ(CountMatches(r.out, "algo.clip must be positive"), 2) << r.out;
  const fs::path good1 = out / "runs" / "algo.clip=0.2__s1",
                 good2 = out / "runs" / "algo.clip=0.2__s2";
  const fs::path bad1 = out / "runs" / "algo.clip=-1__s1";
  for (const fs::path& d : {good1, good2}) {
    for (const char* f : {"config.ini", "summary.json", "eval.json", "checkpoint.bin", "log.txt"})
      EXPECT_TRUE(fs::exists(d / f)) << d << " " << f;
    EXPECT_EQ(ReadJson(d / "status.json").value("state", ""), "done") << d;
    EXPECT_EQ(ReadJson(d / "eval.json").value("episodes", 0), 2) << d;
    EXPECT_NE(Slurp(d / "config.ini").find("clip = 0.2"), std::string::npos) << d;
  }
  EXPECT_NE(Slurp(good2 / "config.ini").find("seed = 2"), std::string::npos);
  // The failure: its status, its log and failures.csv name the error.
  EXPECT_FALSE(fs::exists(bad1 / "summary.json"));
  const nlohmann::json status = ReadJson(bad1 / "status.json");
  EXPECT_EQ(status.value("state", ""), "failed") << status;
  EXPECT_EQ(status.value("exit_code", 0), 2) << status;
  EXPECT_NE(status.value("error", "").find("algo.clip must be positive"), std::string::npos)
      << status;
  EXPECT_NE(Slurp(bad1 / "log.txt").find("algo.clip must be positive"), std::string::npos);
  const std::string failures = Slurp(out / "failures.csv");
  EXPECT_EQ(CountLines(failures), 3) << failures;
  EXPECT_EQ(failures.substr(0, failures.find('\n')), "algo.clip,seed,stage,exit_code,error,log");
  EXPECT_EQ(CountMatches(failures, "-1,1,train,2,algo.clip must be positive,"), 1) << failures;
  EXPECT_EQ(CountMatches(failures, "-1,2,train,2,algo.clip must be positive,"), 1) << failures;
  // The table: a row per grid point with finished and failed seeds; metrics for the good one.
  const std::string md = Slurp(out / "results.md");
  EXPECT_NE(md.find("| algo.clip | runs | failed | return | cost |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 0.2 | 2 | 0 | "), std::string::npos) << md;
  EXPECT_NE(md.find("| -1 | 0 | 2 | - | - |"), std::string::npos) << md;
  EXPECT_NE(md.find(" ["), std::string::npos) << md;  // IQM [95% interval]
  const std::string csv = Slurp(out / "results.csv");
  EXPECT_EQ(CountLines(csv), 3) << csv;
  EXPECT_NE(csv.find("\n0.2,2,0,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\n-1,0,2,-,-,"), std::string::npos) << csv;
  EXPECT_NE(r.out.find("2 done, 2 failed"), std::string::npos) << r.out;
  // train --run-dir never overwrites a finished run.
  const Outcome over = Tailsafe("train --config " + (good1 / "config.ini").string() +
                                " --run-dir " + good1.string());
  EXPECT_EQ(over.exit_code, 2) << over.out;
  EXPECT_NE(over.out.find("already holds a finished run"), std::string::npos) << over.out;

  // A rerun after losing one finished run: it reruns that run and the failed ones, nothing else.
  const auto mtime = fs::last_write_time(good1 / "summary.json");
  fs::remove_all(good2);
  const Outcome again = Tailsafe(cmd + " --jobs 1");
  EXPECT_EQ(again.exit_code, 1) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] skipping algo.clip=0.2 seed 1 (finished)"), 1) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] skipping "), 1) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] running algo.clip=0.2 seed 2"), 1) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] running algo.clip=-1 seed "), 2) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] running "), 3) << again.out;
  EXPECT_NE(again.out.find("1 skipped (finished before), 1 done, 2 failed"), std::string::npos)
      << again.out;
  EXPECT_EQ(fs::last_write_time(good1 / "summary.json"), mtime);
  EXPECT_TRUE(fs::exists(good2 / "eval.json"));
  EXPECT_NE(Slurp(out / "results.md").find("| 0.2 | 2 | 0 | "), std::string::npos);

  // A finished run without its evaluation only reruns the evaluation.
  fs::remove(good1 / "eval.json");
  const Outcome eval = Tailsafe(cmd);
  EXPECT_EQ(eval.exit_code, 1) << eval.out;
  EXPECT_EQ(CountMatches(eval.out, "] evaluating algo.clip=0.2 seed 1"), 1) << eval.out;
  EXPECT_EQ(CountMatches(eval.out, "] running algo.clip=0.2"), 0) << eval.out;
  EXPECT_EQ(CountMatches(eval.out, "] skipping algo.clip=0.2 seed 2"), 1) << eval.out;
  EXPECT_EQ(fs::last_write_time(good1 / "summary.json"), mtime);
  EXPECT_TRUE(fs::exists(good1 / "eval.json"));

  // Finished runs made with other options are not mixed into the table silently.
  std::ofstream(file, std::ios::trunc) << TinySweep("2048");
  const Outcome changed = Tailsafe(cmd);
  EXPECT_EQ(changed.exit_code, 2) << changed.out;
  EXPECT_EQ(CountLines(changed.out), 1) << changed.out;
  EXPECT_NE(changed.out.find("train.steps = 1024"), std::string::npos) << changed.out;
  EXPECT_EQ(fs::last_write_time(good1 / "summary.json"), mtime);
}

// `mpirun ... tailsafe` with 3 ranks (rank 0 coordinates, 2 workers), or empty when this
// tailsafe has no MPI runner or no mpirun is on PATH (then the test checks the error and skips).
std::string Mpirun(const fs::path& root) {
  const fs::path probe = root / "probe.ini";
  std::ofstream(probe) << "[grid]\nalgo.lr = 0.1\n[set]\nenv = chain-cmdp\nalgo = ppo\n";
  const Outcome single =
      Tailsafe("sweep " + probe.string() + " --mpi --out " + (root / "probe").string());
  EXPECT_EQ(single.exit_code, 2) << single.out;
  if (single.out.find("built without MPI") != std::string::npos) {
    EXPECT_NE(single.out.find("libopenmpi-dev"), std::string::npos) << single.out;
    return "";
  }
  // Started without a launcher, MPI has one rank: a clear error, nothing run.
  EXPECT_NE(single.out.find("needs at least 2 MPI ranks"), std::string::npos) << single.out;
  EXPECT_FALSE(fs::exists(root / "probe" / "runs"));
  if (std::system("command -v mpirun > /dev/null") != 0) return "";
  const char* bin = std::getenv("TAILSAFE_BIN");
  // --oversubscribe: 3 ranks on 2 cores; --allow-run-as-root: CI machines run as root.
  return std::string("mpirun --oversubscribe --allow-run-as-root -n 3 ") + (bin ? bin : "tailsafe");
}

// Every result file of a sweep, timing fields aside, with the sweep directory's path replaced
// (failures.csv names the logs).
std::string SweepResults(const fs::path& out) {
  std::string all;
  std::vector<fs::path> runs;
  for (const auto& e : fs::directory_iterator(out / "runs")) runs.push_back(e.path());
  std::sort(runs.begin(), runs.end());
  for (const fs::path& d : runs) {
    all += d.filename().string() + "\n";
    if (fs::exists(d / "summary.json")) all += Results(d);
    for (const char* f : {"config.ini", "eval.json", "checkpoint.bin"})
      if (fs::exists(d / f)) all += std::string(f) + ": " + Slurp(d / f) + "\n";
    nlohmann::json status = ReadJson(d / "status.json");
    all += status.dump() + "\n";
  }
  for (const char* f : {"results.md", "results.csv", "failures.csv"}) {
    std::string text = Slurp(out / f);
    for (std::size_t at; (at = text.find(out.string())) != std::string::npos;)
      text.replace(at, out.string().size(), "OUT");
    all += std::string(f) + ":\n" + text;
  }
  return all;
}

// Issue 18: under mpirun, rank 0 hands the grid points to the workers; the run directories,
// status files and tables equal the local runner's bit for bit (timing fields aside).
TEST_F(CliRun, SweepUnderMpiEqualsTheLocalSweep) {
  const std::string mpirun = Mpirun(root_);
  if (mpirun.empty()) GTEST_SKIP() << "no MPI runner in this build or no mpirun";
  const fs::path file = root_ / "tiny.ini";
  std::ofstream(file) << TinySweep() << "[grid]\nalgo.lr = 3e-4, 1e-3\n";
  const Outcome local = Tailsafe("sweep " + file.string() + " --out " + (root_ / "local").string());
  EXPECT_EQ(local.exit_code, 1) << local.out;  // the clip = -1 points fail
  const std::string cmd =
      mpirun + " sweep " + file.string() + " --mpi --out " + (root_ / "mpi").string();
  const Outcome mpi = Shell(cmd);
  EXPECT_EQ(mpi.exit_code, 1) << mpi.out;
  EXPECT_EQ(CountMatches(mpi.out, "2 worker ranks x 1 in parallel"), 1) << mpi.out;
  EXPECT_EQ(CountMatches(mpi.out, "] running "), 8) << mpi.out;
  EXPECT_GE(CountMatches(mpi.out, "(rank 1)"), 1) << mpi.out;
  EXPECT_GE(CountMatches(mpi.out, "(rank 2)"), 1) << mpi.out;
  EXPECT_EQ(CountMatches(mpi.out, "] done "), 4) << mpi.out;
  EXPECT_EQ(CountMatches(mpi.out, "] FAILED (exit 2): "), 4) << mpi.out;
  EXPECT_EQ(SweepResults(root_ / "local"), SweepResults(root_ / "mpi"));
  // Two runs per worker rank, and a rerun skips everything finished.
  const Outcome two = Shell(mpirun + " sweep " + file.string() + " --mpi --jobs 2 --out " +
                            (root_ / "mpi2").string());
  EXPECT_EQ(two.exit_code, 1) << two.out;
  EXPECT_EQ(CountMatches(two.out, "2 worker ranks x 2 in parallel"), 1) << two.out;
  EXPECT_EQ(SweepResults(root_ / "local"), SweepResults(root_ / "mpi2"));
  const Outcome again = Shell(cmd);
  EXPECT_EQ(again.exit_code, 1) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] skipping "), 4) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] running "), 4) << again.out;  // the failed ones
  // Bad input: rank 0's one error line, exit 2, and the workers stop (no hang).
  const Outcome bad = Shell(mpirun + " sweep " + (root_ / "nothere.ini").string() + " --mpi");
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_EQ(CountMatches(bad.out, "cannot read sweep file"), 1) << bad.out;
}

// The pids of the processes whose command line contains `text`.
std::vector<pid_t> ProcessesWith(const std::string& text) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = Slurp(e.path() / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find(text) != std::string::npos) out.push_back(std::stoi(name));
  }
  return out;
}

pid_t ParentOf(pid_t pid) {
  std::istringstream stat(Slurp(fs::path("/proc") / std::to_string(pid) / "stat"));
  std::string field;
  pid_t ppid = -1;
  stat >> field >> field >> field >> ppid;  // pid (comm) state ppid
  return ppid;
}

// A worker rank killed mid-run ends the launch; its run dies with it; the same command then
// completes the sweep, which equals the local runner's.
TEST_F(CliRun, MpiSweepKilledWorkerLeavesASweepThatARerunCompletes) {
  const std::string mpirun = Mpirun(root_);
  if (mpirun.empty()) GTEST_SKIP() << "no MPI runner in this build or no mpirun";
  const fs::path file = root_ / "long.ini", out = root_ / "mpi";
  // Runs of about 1 s each, so that one is in flight when its worker is killed, with periodic
  // checkpoints, so that the rerun resumes it.
  std::string text = TinySweep("100000");
  text.replace(text.find("algo.clip = 0.2, -1"), 19, "algo.clip = 0.2, 0.1");
  std::ofstream(file) << text << "train.checkpoint_every = 10000\n";
  const std::string cmd = mpirun + " sweep " + file.string() + " --mpi --out " + out.string();
  Outcome first{-1, ""};
  std::thread launch([&] { first = Shell(cmd); });
  // Wait for a run past its first checkpoint, then SIGKILL the worker rank that runs it.
  pid_t worker = -1;
  for (int i = 0; i < 600 && worker < 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    for (const pid_t run : ProcessesWith("--run-dir " + out.string())) {
      const pid_t parent = ParentOf(run);
      const std::string rank = Slurp(fs::path("/proc") / std::to_string(parent) / "cmdline");
      std::istringstream args(Slurp(fs::path("/proc") / std::to_string(run) / "cmdline"));
      std::string arg, run_dir;
      while (std::getline(args, arg, '\0'))
        if (arg == "--run-dir") std::getline(args, run_dir, '\0');
      if (rank.find("--mpi") != std::string::npos && fs::exists(fs::path(run_dir) / "state.bin"))
        worker = parent;
    }
  }
  ASSERT_GT(worker, 0) << "no run reached its first checkpoint";
  ::kill(worker, SIGKILL);
  launch.join();
  EXPECT_NE(first.exit_code, 0) << first.out;
  EXPECT_EQ(CountMatches(first.out, "tailsafe sweep long: 4 runs: "), 0) << first.out;
  // No run outlives its rank (each would hold a directory the rerun deletes).
  for (int i = 0; i < 30 && !ProcessesWith("--run-dir " + out.string()).empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(ProcessesWith("--run-dir " + out.string()).empty());
  int finished = 0;
  for (const auto& e : fs::directory_iterator(out / "runs"))
    finished += fs::exists(e.path() / "status.json") &&
                ReadJson(e.path() / "status.json").value("state", "") == "done";
  EXPECT_LT(finished, 4);

  const Outcome again = Shell(cmd);
  EXPECT_EQ(again.exit_code, 0) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] skipping "), finished) << again.out;
  // The killed worker's run continues from its checkpoint (others may too).
  const int resumed = CountMatches(again.out, "] resuming ");
  EXPECT_GE(resumed, 1) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] running ") + resumed, 4 - finished) << again.out;
  EXPECT_NE(again.out.find(std::to_string(finished) + " skipped (finished before), " +
                           std::to_string(4 - finished) + " done, 0 failed"),
            std::string::npos)
      << again.out;
  const Outcome local = Tailsafe("sweep " + file.string() + " --out " + (root_ / "local").string());
  EXPECT_EQ(local.exit_code, 0) << local.out;
  EXPECT_EQ(SweepResults(root_ / "local"), SweepResults(out));
}

// A local sweep killed with its runs (SIGKILL to its process group) after their first periodic
// checkpoints: the rerun resumes them (`train --resume`) and the sweep ends with the numbers of
// a sweep that was never interrupted.
TEST_F(CliRun, SweepRerunResumesKilledRunsFromTheirCheckpoints) {
  const char* bin = std::getenv("TAILSAFE_BIN");
  ASSERT_NE(bin, nullptr);
  const fs::path file = root_ / "resume.ini", out = root_ / "killed";
  std::string text = TinySweep("100000");
  text.replace(text.find("algo.clip = 0.2, -1"), 19, "algo.clip = 0.2");
  std::ofstream(file) << text << "train.checkpoint_every = 10000\n";
  std::vector<std::string> args = {bin, "sweep", file.string(), "--out", out.string()};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);  // its own group: the runs join it
  posix_spawnattr_setpgroup(&attr, 0);
  posix_spawn_file_actions_t quiet;  // its progress lines to /dev/null
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  ASSERT_EQ(::posix_spawn(&pid, bin, &quiet, &attr, argv.data(), environ), 0);
  posix_spawnattr_destroy(&attr);
  posix_spawn_file_actions_destroy(&quiet);
  const fs::path s1 = out / "runs" / "algo.clip=0.2__s1", s2 = out / "runs" / "algo.clip=0.2__s2";
  int status = 0;
  while (!fs::exists(s1 / "state.bin") || !fs::exists(s2 / "state.bin")) {
    ASSERT_EQ(::waitpid(pid, &status, WNOHANG), 0) << "the sweep ended before the checkpoints";
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(-pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  for (int i = 0; i < 100 && !ProcessesWith("--run-dir " + out.string()).empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(ReadJson(s1 / "status.json").value("state", ""), "running");
  EXPECT_FALSE(fs::exists(s1 / "summary.json"));
  const Outcome again = Tailsafe("sweep " + file.string() + " --out " + out.string());
  EXPECT_EQ(again.exit_code, 0) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] resuming algo.clip=0.2 seed "), 2) << again.out;
  EXPECT_EQ(CountMatches(again.out, "] running "), 0) << again.out;
  EXPECT_NE(Slurp(s1 / "log.txt").find("train --resume"), std::string::npos);
  const Outcome whole = Tailsafe("sweep " + file.string() + " --out " + (root_ / "whole").string());
  EXPECT_EQ(whole.exit_code, 0) << whole.out;
  EXPECT_EQ(SweepResults(root_ / "whole"), SweepResults(out));
  // A killed attempt with other options than the sweep's now is not resumed: it starts afresh.
  nlohmann::json st = ReadJson(s1 / "status.json");
  st["state"] = "running";
  st["options"]["algo.clip"] = "0.3";
  std::ofstream(s1 / "status.json", std::ios::trunc) << st.dump();
  std::ofstream(s1 / "state.bin") << "x";
  const Outcome fresh = Tailsafe("sweep " + file.string() + " --out " + out.string());
  EXPECT_EQ(fresh.exit_code, 0) << fresh.out;
  EXPECT_EQ(CountMatches(fresh.out, "] running algo.clip=0.2 seed 1"), 1) << fresh.out;
  EXPECT_EQ(SweepResults(root_ / "whole"), SweepResults(out));
}

TEST_F(CliRun, SweepBadInputIsOneLineNamingTheCulprit) {
  const std::string set = "[set]\nenv = chain-cmdp\nalgo = ppo-lag\n";
  struct Case {
    std::string file;  // sweep file text; empty: no file written
    std::string args;  // after the file
    std::string culprit;
  };
  const std::vector<Case> cases = {
      {"", "", "missing.ini"},
      {"[sweep]\nseeds = 1\n" + set, "", "[grid]"},
      {"[sweep]\njobz = 2\n[grid]\nalgo.lr = 0.1\n" + set, "", "jobz"},
      {"[grid]\nalgo.lr =\n" + set, "", "algo.lr"},
      {"[grid]\nalgo.lr = 0.1,,0.2\n" + set, "", "algo.lr"},
      {"[grid]\nalgo.lr = 0.1, 0.1\n" + set, "", "'0.1' listed twice"},
      {"[sweep]\nseeds = 1,x\n[grid]\nalgo.lr = 0.1\n" + set, "", "seeds"},
      {"[sweep]\njobs = many\n[grid]\nalgo.lr = 0.1\n" + set, "", "jobs"},
      {"[grid]\nalgo.lr = 0.1\n" + set, "--jobs 0", "--jobs"},
      {"[grid]\nalgo.lr = 0.1\n" + set, "--jobs two", "jobs"},
      {"[grid]\nseed = 1, 2\n" + set, "", "seeds come from [sweep] seeds"},
      {"[grid]\nalgo = ppo, cpo\n" + set, "", "train.algo"},
      {"[grids]\nalgo.lr = 0.1\n" + set, "", "[grids]"},
      {"[sweep]\nconfig = nothere.ini\n[grid]\nalgo.lr = 0.1\n" + set, "", "nothere.ini"},
      {"[grid]\nalgo.lr = 0.1\n[set]\nenv = chain-cmdp\n", "", "train.algo"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const fs::path file =
        root_ / (c.file.empty() ? "missing.ini" : "case" + std::to_string(i) + ".ini");
    if (!c.file.empty()) std::ofstream(file) << c.file;
    const Outcome r =
        Tailsafe("sweep " + file.string() + " --out " + (root_ / "out").string() + " " + c.args);
    EXPECT_EQ(r.exit_code, 2) << c.file << c.args << "\n" << r.out;
    EXPECT_EQ(CountLines(r.out), 1) << c.file << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.culprit), std::string::npos) << c.file << c.args << "\n" << r.out;
  }
  EXPECT_FALSE(fs::exists(root_ / "out" / "runs"));  // nothing ran
  const Outcome none = Tailsafe("sweep");
  EXPECT_EQ(none.exit_code, 2) << none.out;
  EXPECT_NE(none.out.find("sweep file"), std::string::npos) << none.out;
  const Outcome help = Tailsafe("sweep --help");
  EXPECT_EQ(help.exit_code, 0);
  for (const char* text : {"--jobs", "--out", "[grid]", "[set]", "seeds"})
    EXPECT_NE(help.out.find(text), std::string::npos) << text;
  const Outcome both = Tailsafe("train --env chain-cmdp --algo ppo --run-dir " +
                                (root_ / "r").string() + " --out " + root_.string());
  EXPECT_EQ(both.exit_code, 2) << both.out;
  EXPECT_NE(both.out.find("--run-dir"), std::string::npos) << both.out;
}

TEST(Cli, BenchListsTheReportedCases) {
  const Outcome r = Tailsafe("bench --list");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* name :
       {"mlp_fwd_bwd/batch=64", "mlp_fwd_bwd/batch=100", "mlp_fwd_bwd/batch=256",
        "mlp_fwd_bwd/batch=1024", "mlp_fwd_bwd/batch=4096", "mlp_fwd_bwd_relu/batch=100",
        "mlp_fwd_bwd_relu/batch=256", "ppo_update/minibatch=64", "ppo_update/minibatch=4096"})
    EXPECT_NE(r.out.find(std::string(name) + "\n"), std::string::npos) << name;
}

TEST(Cli, BenchJsonPrintsOneObjectPerFigure) {
  const Outcome r = Tailsafe("bench --json --filter mlp_fwd_bwd/batch=64");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  std::istringstream in(r.out);
  std::string l;
  int figures = 0;
  while (std::getline(in, l)) {
    // One JSON object per line with exactly the three members.
    const nlohmann::json f = nlohmann::json::parse(l, nullptr, /*allow_exceptions=*/false);
    ASSERT_TRUE(f.is_object() && f.size() == 3) << l;
    ASSERT_TRUE(f["name"].is_string() && f["value"].is_number() && f["unit"].is_string()) << l;
    EXPECT_GT(f["value"].get<double>(), 0.0) << l;
    if (f["name"] == "mlp_fwd_bwd/batch=64") {
      EXPECT_EQ(f["unit"], "samples/s");
    }
    if (f["name"] == "mlp_fwd_bwd/batch=64/gflops") {
      EXPECT_EQ(f["unit"], "GFLOP/s");
    }
    ++figures;
  }
  EXPECT_EQ(figures, 2);
}

}  // namespace
