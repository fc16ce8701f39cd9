// Config's provenance: a given key wins over a task's recommended setting, which wins over the
// option's default; config.ini marks task settings (with why) and command-line values, and a
// rerun from it keeps the marks; every task setting is a key its learners read.
#include "experiments/runner/config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "experiments/runner/options.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/run.h"

namespace tailsafe::experiments {
namespace {

TEST(Config, GivenKeysWinOverTaskSettingsWhichWinOverDefaults) {
  Config c;
  c.Set("algo.lr", "0.001");
  c.Recommend("algo.lr", "0.01", "a reason");
  c.Recommend("algo.gamma", "0.9", "another reason");
  EXPECT_DOUBLE_EQ(c.GetDouble("algo.lr", 3e-4), 0.001);
  EXPECT_DOUBLE_EQ(c.GetDouble("algo.gamma", 0.99), 0.9);
  EXPECT_DOUBLE_EQ(c.GetDouble("algo.lambda", 0.95), 0.95);
  EXPECT_EQ(c.SourceOf("algo.lr"), ValueSource::kCommandLine);
  EXPECT_EQ(c.SourceOf("algo.gamma"), ValueSource::kTask);
  EXPECT_EQ(c.SourceOf("algo.lambda"), ValueSource::kDefault);
  EXPECT_NO_THROW(c.CheckAllUsed()) << "a recommendation nobody reads is no unknown key";
  Config unread;
  unread.Recommend("algo.nothing", "1", "unused");
  EXPECT_NO_THROW(unread.CheckAllUsed());

  const std::string ini = c.ToIni();
  EXPECT_NE(ini.find("lr = 0.001  # command line\n"), std::string::npos) << ini;
  EXPECT_NE(ini.find("gamma = 0.9  # task: another reason\n"), std::string::npos) << ini;
  EXPECT_NE(ini.find("lambda = 0.95\n"), std::string::npos) << ini;

  // A rerun from config.ini reads the same values with the same marks.
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / "tailsafe_config_test.ini";
  std::ofstream(path) << ini;
  Config again;
  again.LoadIni(path.string());
  EXPECT_DOUBLE_EQ(again.GetDouble("algo.lr", 3e-4), 0.001);
  EXPECT_DOUBLE_EQ(again.GetDouble("algo.gamma", 0.99), 0.9);
  EXPECT_DOUBLE_EQ(again.GetDouble("algo.lambda", 0.95), 0.95);
  EXPECT_EQ(again.SourceOf("algo.gamma"), ValueSource::kTask);
  EXPECT_EQ(again.SourceOf("algo.lambda"), ValueSource::kConfig);
  EXPECT_EQ(again.ToIni(), ini);
  std::filesystem::remove(path);
}

// Each task setting names a task, a family and a key that a learner of the family reads, so
// none is silently ignored: reading the algorithm's options resolves the key.
TEST(TaskSettings, NameKnownTasksFamiliesAndKeysTheirLearnersRead) {
  std::set<std::string> envs, algos;
  for (const EnvEntry& e : EnvRegistry()) envs.insert(e.name);
  for (const AlgoEntry& a : AlgoRegistry()) algos.insert(a.name);
  ASSERT_FALSE(TaskSettings().empty());
  for (const TaskSetting& t : TaskSettings()) {
    EXPECT_TRUE(envs.count(t.env)) << t.env;
    EXPECT_TRUE(t.family == "on-policy" || t.family == "off-policy" || t.family == "every" ||
                algos.count(t.family))
        << t.family;
    EXPECT_FALSE(t.why.empty()) << t.key;
    for (const AlgoEntry& a : AlgoRegistry()) {
      if (!InFamily(t.family, a.name)) continue;
      Config c;
      c.Set("train.env", t.env);
      c.Set("train.algo", a.name);
      ApplyTaskSettings(t.env, a.name, c);
      ReadAlgo(a.name, c);
      RunKeys run;  // train.* keys
      ReadFields(c, "", run);
      MakeEnv(t.env, c);  // env.* keys
      EXPECT_TRUE(c.WasRead(t.key)) << a.name << " does not read " << t.key;
      EXPECT_EQ(c.SourceOf(t.key), ValueSource::kTask) << a.name << " " << t.key;
    }
  }
}

// A family is on-policy, off-policy, every, or one algorithm by name.
TEST(TaskSettings, FamiliesNameLearnerSets) {
  EXPECT_TRUE(InFamily("on-policy", "cpo"));
  EXPECT_FALSE(InFamily("on-policy", "sac-lag"));
  EXPECT_TRUE(InFamily("off-policy", "wcsac"));
  EXPECT_TRUE(InFamily("every", "ppo"));
  EXPECT_TRUE(InFamily("ppo-lag", "ppo-lag"));
  EXPECT_FALSE(InFamily("ppo-lag", "ppo-pid"));
  EXPECT_FALSE(InFamily("ppo-lag", "cpo"));
}

}  // namespace
}  // namespace tailsafe::experiments
