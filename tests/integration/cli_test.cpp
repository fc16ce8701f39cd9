// Smoke tests of the `tailsafe` executable: exit codes, error lines, bench output format.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <cstdlib>
#include <regex>
#include <sstream>
#include <string>

namespace {

struct Outcome {
  int exit_code;
  std::string out;  // stdout and stderr
};

Outcome Tailsafe(const std::string& args) {
  const char* bin = std::getenv("TAILSAFE_BIN");
  EXPECT_NE(bin, nullptr) << "TAILSAFE_BIN is not set (run through meson test)";
  const std::string cmd = std::string(bin ? bin : "tailsafe") + " " + args + " 2>&1";
  std::FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

int CountLines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(Cli, HelpListsTheCommands) {
  const Outcome r = Tailsafe("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("bench"), std::string::npos);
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
  for (const char* name : {"cartpole-safe", "point-circle", "half-cheetah-safe", "drone-landing",
                           "safe-navigation", "pendulum", "chain-cmdp", "risky-bandit"})
    EXPECT_NE(r.out.find(std::string(name) + " "), std::string::npos) << name << "\n" << r.out;
  const Outcome algos = Tailsafe("list algos");
  for (const char* name : {"ppo ", "ppo-lag ", "ppo-pid "}) EXPECT_NE(algos.out.find(name), std::string::npos) << name;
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

// The summary.json without the timing fields (which differ between runs).
std::string StableSummary(const fs::path& dir) {
  std::istringstream in(Slurp(dir / "summary.json"));
  std::string line, out;
  while (std::getline(in, line))
    if (line.find("steps_per_s") == std::string::npos && line.find("wall_s") == std::string::npos) out += line + "\n";
  return out;
}

class CliRun : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("tailsafe_cli_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  std::string Tiny() const {
    return " --steps 1024 --set train.num_envs=2 --set algo.steps_per_env=256 --set eval.episodes=3 --quiet --out " +
           root_.string();
  }
  fs::path root_;
};

TEST_F(CliRun, TrainLeavesACompleteRunDirectoryAndEvalWritesEvalJson) {
  const Outcome r = Tailsafe("train --env cartpole-safe --algo ppo-lag --seed 3" + Tiny());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const fs::path dir = RunDir(r.out);
  ASSERT_TRUE(fs::is_directory(dir)) << r.out;
  EXPECT_NE(dir.filename().string().find("cartpole-safe__ppo-lag__s3__"), std::string::npos);
  for (const char* f : {"config.ini", "progress.csv", "progress.jsonl", "summary.json", "checkpoint.bin"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  const std::string csv = Slurp(dir / "progress.csv");
  for (const char* col : {"step", "return_mean", "cost_mean", "lagrange_multiplier", "steps_per_s"})
    EXPECT_NE(csv.substr(0, csv.find('\n')).find(col), std::string::npos) << col;
  const std::string summary = Slurp(dir / "summary.json");
  for (const char* key : {"\"episodes\"", "\"return_mean\"", "\"cost_mean\"", "\"cvr\"", "\"acv\"",
                          "\"safety_margin\"", "\"swp\"", "\"exceed_rate\"", "\"cost_cvar\"",
                          "\"training_cost_total\""})
    EXPECT_NE(summary.find(key), std::string::npos) << key;
  const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 4");
  ASSERT_EQ(e.exit_code, 0) << e.out;
  const std::string eval = Slurp(dir / "eval.json");
  EXPECT_NE(eval.find("\"episodes\": 4"), std::string::npos) << eval;
  EXPECT_NE(eval.find("\"cost_cvar\""), std::string::npos);
  // The resolved config reruns the same experiment: same seed, same numbers.
  const Outcome again = Tailsafe("train --config " + (dir / "config.ini").string() + " --quiet --out " + root_.string());
  ASSERT_EQ(again.exit_code, 0) << again.out;
  const fs::path dir2 = RunDir(again.out);
  ASSERT_NE(dir2, dir);
  EXPECT_EQ(StableSummary(dir), StableSummary(dir2));
  EXPECT_EQ(Slurp(dir / "checkpoint.bin"), Slurp(dir2 / "checkpoint.bin"));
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

TEST_F(CliRun, OffPolicyAlgorithmsTrainEvaluateAndNameTheirBadKeys) {
  const Outcome list = Tailsafe("list algos");
  for (const char* name : {"sac-lag ", "wcsac "}) EXPECT_NE(list.out.find(name), std::string::npos) << name;
  const std::string tiny = " --steps 400 --set algo.learning_starts=300 --set algo.batch_size=16 --set algo.steps_per_epoch=200"
                           " --set algo.buffer_size=1000 --set eval.episodes=2 --quiet --out " + root_.string();
  for (const char* algo : {"sac-lag", "wcsac"}) {
    const Outcome r = Tailsafe(std::string("train --env point-circle --algo ") + algo + tiny);
    ASSERT_EQ(r.exit_code, 0) << algo << "\n" << r.out;
    const fs::path dir = RunDir(r.out);
    for (const char* f : {"config.ini", "progress.csv", "summary.json", "checkpoint.bin"})
      EXPECT_TRUE(fs::exists(dir / f)) << algo << " " << f;
    const std::string csv = Slurp(dir / "progress.csv");
    for (const char* col : {"step", "return_mean", "cost_mean", "lagrange_multiplier", "steps_per_s"})
      EXPECT_NE(csv.substr(0, csv.find('\n')).find(col), std::string::npos) << col;
    EXPECT_EQ(CountLines(csv), 3) << "a header and one row per 200-step epoch";
    for (const char* key : {"\"cost_cvar\"", "\"training_cost_total\"", "\"lagrange_multiplier\""})
      EXPECT_NE(Slurp(dir / "summary.json").find(key), std::string::npos) << key;
    const Outcome e = Tailsafe("eval " + dir.string() + " --episodes 2");
    ASSERT_EQ(e.exit_code, 0) << e.out;
    EXPECT_NE(Slurp(dir / "eval.json").find("\"episodes\": 2"), std::string::npos);
    // The resolved config reruns the same numbers.
    const Outcome again = Tailsafe("train --config " + (dir / "config.ini").string() + " --quiet --out " + root_.string());
    ASSERT_EQ(again.exit_code, 0) << again.out;
    EXPECT_EQ(Slurp(dir / "checkpoint.bin"), Slurp(RunDir(again.out) / "checkpoint.bin")) << algo;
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
    const Outcome r = Tailsafe("train --env cartpole-safe --algo ppo-lag --seed " + std::to_string(seed) + Tiny());
    ASSERT_EQ(r.exit_code, 0) << r.out;
  }
  for (const char* file : {"curves.png", "curves.pdf"}) {
    const fs::path out = root_ / file;
    const Outcome p = Tailsafe("plot " + root_.string() + " --out " + out.string());
    ASSERT_EQ(p.exit_code, 0) << p.out;
    ASSERT_TRUE(fs::exists(out));
    EXPECT_GT(fs::file_size(out), 5000u) << file;  // a real figure, not an empty page
    const std::string head = Slurp(out).substr(0, 8);
    EXPECT_TRUE(head.find("PNG") != std::string::npos || head.find("%PDF") != std::string::npos) << file;
  }
  const Outcome bars = Tailsafe("plot " + root_.string() + " --kind bars --out " + (root_ / "bars.png").string());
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
}

TEST_F(CliRun, BaselineEvaluation) {
  const Outcome r = Tailsafe("eval --env cartpole-safe --policy random --episodes 5 --out " + root_.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(Slurp(root_ / "eval.json").find("\"episodes\": 5"), std::string::npos);
  const Outcome z = Tailsafe("eval --env safe-navigation --policy zero --episodes 2");
  EXPECT_EQ(z.exit_code, 0) << z.out;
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

TEST(Cli, BenchListsTheReportedCases) {
  const Outcome r = Tailsafe("bench --list");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* name : {"mlp_fwd_bwd/batch=64", "mlp_fwd_bwd/batch=256",
                           "mlp_fwd_bwd/batch=1024", "mlp_fwd_bwd/batch=4096",
                           "ppo_update/minibatch=64", "ppo_update/minibatch=4096"})
    EXPECT_NE(r.out.find(std::string(name) + "\n"), std::string::npos) << name;
}

TEST(Cli, BenchJsonPrintsOneObjectPerFigure) {
  const Outcome r = Tailsafe("bench --json --filter mlp_fwd_bwd/batch=64");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const std::regex line(R"re(\{"name": "([^"]+)", "value": ([0-9.eE+-]+), "unit": "([^"]+)"\})re");
  std::istringstream in(r.out);
  std::string l;
  int figures = 0;
  while (std::getline(in, l)) {
    std::smatch m;
    ASSERT_TRUE(std::regex_match(l, m, line)) << l;
    EXPECT_GT(std::stod(m[2]), 0.0) << l;
    if (m[1] == "mlp_fwd_bwd/batch=64") {
      EXPECT_EQ(m[3], "samples/s");
    }
    if (m[1] == "mlp_fwd_bwd/batch=64/gflops") {
      EXPECT_EQ(m[3], "GFLOP/s");
    }
    ++figures;
  }
  EXPECT_EQ(figures, 2);
}

}  // namespace
