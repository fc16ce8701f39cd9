#include "envs/vector_env.h"

#include <gtest/gtest.h>

#include <chrono>

#include "envs/cartpole.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::envs {
namespace {

std::vector<std::unique_ptr<Env>> MakeCartPoles(int n) {
  std::vector<std::unique_ptr<Env>> envs;
  CartPoleOptions o;
  o.randomize.mass_scale_min = 0.7, o.randomize.mass_scale_max = 1.3;
  o.randomize.obs_noise_std = 0.01;
  for (int i = 0; i < n; ++i) envs.push_back(std::make_unique<CartPoleSafe>(o));
  return envs;
}

TEST(VectorEnv, EqualsSteppingTheEnvsOneByOneBitForBit) {
  const int n = 5, steps = 300;
  VectorEnv venv(MakeCartPoles(n), 2);
  venv.Seed(42);
  auto serial = MakeCartPoles(n);
  const core::Rng root(42);
  for (int i = 0; i < n; ++i) serial[i]->Seed(root.Split(static_cast<std::uint64_t>(i)).key());

  core::Matrix<float> obs(4, n), serial_obs(4, n);
  venv.Reset(obs);
  for (int i = 0; i < n; ++i) serial[i]->Reset(serial_obs.col(i));
  ASSERT_EQ(obs, serial_obs);

  VectorStepOutput out;
  out.Resize(venv.spec(), n);
  StepOutput one;
  one.Resize(venv.spec());
  core::Rng rng(1);
  int resets = 0;
  for (int t = 0; t < steps; ++t) {
    core::Matrix<float> actions(1, n);
    for (int i = 0; i < n; ++i) actions(0, i) = static_cast<float>(rng.Uniform(-1, 1));
    ASSERT_TRUE(venv.Step(actions, out).ok());
    for (int i = 0; i < n; ++i) {
      ASSERT_TRUE(serial[i]->Step(actions.col(i), one).ok());
      ASSERT_EQ(out.rewards(i), one.reward);
      ASSERT_EQ(out.costs(0, i), one.costs(0));
      ASSERT_EQ(out.terminated[i], one.terminated);
      ASSERT_EQ(out.truncated[i], one.truncated);
      if (one.terminated || one.truncated) {
        ASSERT_EQ(core::Vector<float>(out.final_obs.col(i)), one.obs);
        core::Vector<float> reset_obs(4);
        serial[i]->Reset(reset_obs);
        ASSERT_EQ(core::Vector<float>(out.obs.col(i)), reset_obs);
        ++resets;
      } else {
        ASSERT_EQ(core::Vector<float>(out.obs.col(i)), one.obs);
      }
    }
  }
  EXPECT_GT(resets, 5);  // random actions drop the pole: auto-reset was exercised
}

TEST(VectorEnv, ThreadCountDoesNotChangeTheResult) {
  const int n = 6;
  auto run = [&](int threads) {
    VectorEnv venv(MakeCartPoles(n), threads);
    venv.Seed(9);
    core::Matrix<float> obs(4, n);
    venv.Reset(obs);
    VectorStepOutput out;
    out.Resize(venv.spec(), n);
    core::Matrix<float> actions = core::Matrix<float>::Constant(1, n, 0.3f);
    core::Matrix<float> trace(4, 0);
    for (int t = 0; t < 200; ++t) EXPECT_TRUE(venv.Step(actions, out).ok());
    return core::Matrix<float>(out.obs);
  };
  EXPECT_EQ(run(1), run(2));
  EXPECT_EQ(run(2), run(3));
}

// An env whose step takes `seconds` of busy waiting.
class TimedEnv final : public Env {
 public:
  explicit TimedEnv(double seconds) : Env(Spec(), {}), seconds_(seconds) {}

 protected:
  void DoReset(core::VectorRef<float> obs) override { obs(0) = 0.0f; }
  bool DoStep(const float*, StepOutput& out) override {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds_);
    while (std::chrono::steady_clock::now() < until) {
    }
    out.obs(0) = 0.0f;
    out.reward = 1.0f;
    out.costs(0) = 0.0f;
    return true;
  }

 private:
  double seconds_;
  static EnvSpec Spec() {
    EnvSpec spec;
    spec.name = "timed";
    spec.obs_dim = 1;
    spec.act_dim = 1;
    spec.act_low = core::Vector<float>::Constant(1, -1.0f);
    spec.act_high = core::Vector<float>::Constant(1, 1.0f);
    spec.num_costs = 1;
    spec.max_episode_steps = 1000;
    spec.dt = 1;
    return spec;
  }
};

bool SteppedInParallel(double seconds_per_step, int num_envs, int threads) {
  std::vector<std::unique_ptr<Env>> envs;
  for (int i = 0; i < num_envs; ++i) envs.push_back(std::make_unique<TimedEnv>(seconds_per_step));
  VectorEnv venv(std::move(envs), threads);
  core::Matrix<float> obs(1, num_envs);
  venv.Reset(obs);
  VectorStepOutput out;
  out.Resize(venv.spec(), num_envs);
  const core::Matrix<float> actions = core::Matrix<float>::Zero(1, num_envs);
  for (int t = 0; t < VectorEnv::kCalibrationSteps + 2; ++t)
    EXPECT_TRUE(venv.Step(actions, out).ok());
  EXPECT_EQ(out.rewards, core::RowVector<float>::Ones(num_envs));
  return venv.stepping_in_parallel();
}

TEST(VectorEnv, HandsTheEnvsToWorkersOnlyWhereTheirStepsOutweighTheHandOff) {
  // About 0.1 us of work per thread and step (optimised; -O0 with the sanitizers is slower).
  if (!testing::UnderSanitizer()) EXPECT_FALSE(SteppedInParallel(0.0, 4, 2));
  EXPECT_TRUE(SteppedInParallel(20e-6, 4, 2));   // 40 us per thread and step
  EXPECT_FALSE(SteppedInParallel(20e-6, 4, 1));  // one thread: the caller alone
  EXPECT_TRUE(SteppedInParallel(5e-6, 2, 2));    // 5 us per thread
}

TEST(VectorEnv, ReportsABadAction) {
  VectorEnv venv(MakeCartPoles(2), 2);
  core::Matrix<float> obs(4, 2);
  venv.Reset(obs);
  VectorStepOutput out;
  out.Resize(venv.spec(), 2);
  core::Matrix<float> actions = core::Matrix<float>::Zero(1, 2);
  actions(0, 1) = NAN;
  const core::Status s = venv.Step(actions, out);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("not finite"), std::string::npos);
}

}  // namespace
}  // namespace tailsafe::envs
