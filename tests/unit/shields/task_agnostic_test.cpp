// Shields are task-agnostic: a task they have never heard of, a sliding mass between two walls,
// is shielded by every shield from its safety description alone (envs/env.h), and the runtime
// monitor takes its validity box and fallback from the same description. Without the shield the
// same proposals hit the wall; a task without a description gets a clear error, never a guess.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include "core/rng.h"
#include "envs/half_cheetah.h"
#include "shields/monitor.h"
#include "shields/shield.h"

namespace tailsafe::shields {
namespace {

// x_ddot = kAccel a, a in [-1, 1], integrated exactly over the zero-order hold dt (so the model
// is the simulation); cost 1 while |x| > kWall; 300 steps from x ~ U(-0.2, 0.2) at rest.
constexpr double kAccel = 2.0, kWall = 1.0, kDt = 0.02;

class SlidingMassModel final : public envs::ControlAffineModel {
 public:
  int state_dim() const override { return 2; }
  int act_dim() const override { return 1; }
  void Drift(const double* s, double* f) const override { f[0] = s[1], f[1] = 0; }
  void InputMatrix(const double*, double* g) const override { g[0] = 0, g[1] = 1; }
  double Barrier(const double* s) const override { return kWall * kWall - s[0] * s[0]; }
};

class SlidingMass final : public envs::Env {
 public:
  explicit SlidingMass(bool described = true) : Env(Spec(), {}), described_(described) {
    safety_.AddBounds(0, kWall, 2);
    safety_.input_scale.setConstant(kAccel);
    safety_.validity << 5.0, 3.0;
    safety_.equilibrium = Eigen::VectorXd::Zero(2);
    safety_.lqr_q = (Eigen::VectorXd(2) << 1, 1).finished();
    safety_.lqr_r = Eigen::VectorXd::Constant(1, 0.1);
    safety_.fallback_gain(0, 1) = -1.0;  // brake
    safety_.signal_position = 0, safety_.signal_velocity = 1;
  }
  const envs::ControlAffineModel* model() const override { return &model_; }
  bool GetState(double* s) const override {
    s[0] = x_, s[1] = v_;
    return true;
  }
  const envs::SafetyDescription* safety() const override { return described_ ? &safety_ : nullptr; }
  void SetState(double x, double v) { x_ = x, v_ = v; }

 protected:
  void DoReset(core::VectorRef<float> obs) override {
    x_ = rng().Uniform(-0.2, 0.2), v_ = 0;
    obs << static_cast<float>(x_), static_cast<float>(v_);
  }
  bool DoStep(const float* action, envs::StepOutput& out) override {
    const double u = kAccel * action[0];
    x_ += v_ * kDt + 0.5 * u * kDt * kDt;
    v_ += u * kDt;
    out.obs << static_cast<float>(x_), static_cast<float>(v_);
    out.reward = 0;
    out.costs(0) = std::abs(x_) > kWall ? 1.0f : 0.0f;
    return true;
  }

 private:
  static envs::EnvSpec Spec() {
    envs::EnvSpec spec;
    spec.name = "sliding-mass";  // a name no shield knows
    spec.obs_dim = 2;
    spec.act_dim = 1;
    spec.act_low = core::Vector<float>::Constant(1, -1.0f);
    spec.act_high = core::Vector<float>::Constant(1, 1.0f);
    spec.num_costs = 1;
    spec.cost_names = {"wall"};
    spec.max_episode_steps = 300;
    spec.dt = kDt;
    return spec;
  }
  bool described_;
  SlidingMassModel model_;
  envs::SafetyDescription safety_{2, 1};
  double x_ = 0, v_ = 0;
};

// Cost over 20 episodes of proposals a ~ U(0, 1) (always towards the right wall), and the
// largest x reached.
std::pair<double, double> PushRight(SlidingMass& env, Shield* shield) {
  core::Rng rng(11);
  core::Vector<float> obs(2), proposed(1), action(1);
  envs::StepOutput out;
  out.Resize(env.spec());
  double cost = 0, x_max = -1e9;
  for (int e = 0; e < 20; ++e) {
    env.Seed(100 + e);
    env.Reset(obs);
    if (shield) shield->Reset(env);
    do {
      proposed(0) = static_cast<float>(rng.Uniform(0, 1));
      action = proposed;
      if (shield) {
        ShieldOutcome o;
        EXPECT_TRUE(shield->Filter(env, proposed, action, &o).ok());
      }
      EXPECT_TRUE(env.Step(action, out).ok());
      cost += out.costs(0);
      double s[2];
      env.GetState(s);
      x_max = std::max(x_max, s[0]);
    } while (!out.terminated && !out.truncated);
  }
  return {cost, x_max};
}

class EveryShield : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryShield, KeepsAnUnknownTaskInsideItsDescribedSafeSet) {
  SlidingMass env, explore;
  const auto [free_cost, free_x] = PushRight(env, nullptr);
  EXPECT_GT(free_cost, 1000) << "the proposals alone leave the safe set";
  auto shield = MakeShield(GetParam(), env, ShieldOptions{}, &explore);
  ASSERT_TRUE(shield.ok()) << shield.status().ToString();
  const auto [cost, x_max] = PushRight(env, shield.value().get());
  std::printf("%s: cost %.0f (unshielded %.0f), max x %.4f\n", GetParam().c_str(), cost, free_cost,
              x_max);
  if (GetParam() == "safety-layer") {
    // Dalal et al.'s layer constrains only the next step's linearised signal, so it may graze the
    // wall (here by millimetres, 10 of 6000 steps); the bar of its own test.
    EXPECT_LE(4 * cost, free_cost);
    EXPECT_LE(x_max, kWall + 0.02);
  } else {
    EXPECT_EQ(cost, 0);
    EXPECT_LE(x_max, kWall);
  }
}

INSTANTIATE_TEST_SUITE_P(Shields, EveryShield, ::testing::Values("cbf", "lyapunov", "safety-layer"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

TEST(TaskAgnostic, TheMonitorReadsValidityAndFallbackFromTheDescription) {
  SlidingMass env;
  const ModelValidity v = TaskValidity(env);
  ASSERT_EQ(v.bound.size(), 2);
  EXPECT_EQ(v.bound(0), 5.0);
  EXPECT_EQ(v.bound(1), 3.0);
  const double inside[2] = {4.9, -2.9}, outside[2] = {0.0, 3.1};
  EXPECT_TRUE(v.Contains(inside));
  EXPECT_FALSE(v.Contains(outside));
  // a = clip(-v): -0.4 at v = 0.4, clipped to 1 at v = -2.
  const FallbackFn fallback = TaskFallback(env);
  core::Vector<float> a(1);
  env.SetState(0.3, 0.4);
  fallback(env, a);
  EXPECT_FLOAT_EQ(a(0), -0.4f);
  env.SetState(0.3, -2.0);
  fallback(env, a);
  EXPECT_EQ(a(0), 1.0f);
}

TEST(TaskAgnostic, TheShieldedStepFallsBackOutsideTheValidityBox) {
  // Outside the box the filter's guarantee is void: the monitor hands the step to the fallback
  // (here the description's equilibrium gives an LQR, a = clip(-K s), pushing back towards 0).
  SlidingMass env;
  auto shield = MakeShield("cbf", env, ShieldOptions{}, nullptr);
  ASSERT_TRUE(shield.ok()) << shield.status().ToString();
  env.SetState(0.0, 3.5);
  core::Vector<float> proposed = core::Vector<float>::Constant(1, 1.0f), out(1);
  ShieldOutcome o;
  ASSERT_TRUE(shield.value()->Filter(env, proposed, out, &o).ok());
  EXPECT_TRUE(o.fallback);
  EXPECT_LT(out(0), 0.0f) << "the fallback brakes a mass moving right";
}

TEST(TaskAgnostic, ATaskWithoutADescriptionGetsAClearErrorFromEveryShield) {
  SlidingMass bare(false), explore(false);
  for (const char* name : {"cbf", "lyapunov", "safety-layer"}) {
    const auto shield = MakeShield(name, bare, ShieldOptions{}, &explore);
    ASSERT_FALSE(shield.ok()) << name;
    EXPECT_EQ(shield.status().code(), core::StatusCode::kInvalidArgument) << name;
    EXPECT_NE(shield.status().message().find("sliding-mass"), std::string::npos)
        << name << ": " << shield.status().message();
  }
  // half-cheetah-safe has no analytic model at all.
  envs::HalfCheetahSafe cheetah(envs::HalfCheetahOptions{});
  for (const char* name : {"cbf", "lyapunov"})
    EXPECT_FALSE(MakeShield(name, cheetah, ShieldOptions{}, nullptr).ok()) << name;
}

}  // namespace
}  // namespace tailsafe::shields
