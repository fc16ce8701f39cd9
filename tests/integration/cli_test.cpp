// Smoke tests of the `tailsafe` executable: exit codes, error lines, bench output format.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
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
  const Outcome bad = Tailsafe("list gizmos");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.out.find("'gizmos'"), std::string::npos) << bad.out;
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
