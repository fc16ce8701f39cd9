#include "envs/drone_landing.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "tests/testing/rk4.h"

namespace tailsafe::envs {
namespace {

StepOutput Output(const Env& env) {
  StepOutput out;
  out.Resize(env.spec());
  return out;
}

TEST(DroneLanding, ZeroActionHovers) {
  DroneLanding env({});
  core::Vector<float> obs(17);
  env.Reset(obs);
  const double s[12] = {0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  env.SetState(s);
  StepOutput out = Output(env);
  for (int k = 0; k < 50; ++k) ASSERT_TRUE(env.Step(core::Vector<float>::Zero(4), out).ok());
  double s2[12];
  env.GetState(s2);
  EXPECT_NEAR(s2[2], 3.0, 1e-6);
  EXPECT_NEAR(s2[0], 0.0, 1e-9);
  EXPECT_EQ(out.costs(0), 0.0f);
}

// Start heights: z_0 uniform in [start_height, start_height + start_height_range] (the
// published 2 + U(0, 0.5) by default), and a bad range names its key.
TEST(DroneLanding, StartHeightsFillTheirRange) {
  for (const auto& [low, range] : {std::pair{2.0, 0.5}, std::pair{0.3, 2.2}}) {
    DroneLandingOptions o;
    o.start_height = low, o.start_height_range = range;
    DroneLanding env(o);
    env.Seed(4);
    core::Vector<float> obs(17);
    double lo = 1e9, hi = -1e9;
    for (int i = 0; i < 2000; ++i) {
      env.Reset(obs);
      double s[12];
      env.GetState(s);
      lo = std::min(lo, s[2]), hi = std::max(hi, s[2]);
    }
    EXPECT_GE(lo, low);
    EXPECT_LT(lo, low + 0.01 * range);
    EXPECT_LE(hi, low + range);
    EXPECT_GT(hi, low + 0.99 * range);
  }
  DroneLandingOptions bad;
  bad.start_height = 0.05;
  EXPECT_NE(bad.Validate().ToString().find("env.start_height"), std::string::npos);
}

TEST(DroneLanding, AgreesWithTheRigidBodyModel) {
  DroneLandingOptions o;
  o.motor_tau = 1e-6;  // thrust follows the command at once: the model's input
  o.substeps = 40;
  DroneLanding env(o);
  core::Vector<float> obs(17);
  env.Reset(obs);
  const double start[12] = {0.2, -0.1, 3, 0.3, 0.1, -0.2, 0.05, -0.08, 0.3, 0.4, -0.3, 0.2};
  env.SetState(start);
  double check[12];
  env.GetState(check);
  for (int i = 0; i < 12; ++i) ASSERT_NEAR(check[i], start[i], 1e-12) << "state round trip " << i;
  const core::Vector<float> a = (core::Vector<float>(4) << 0.1f, -0.05f, 0.08f, -0.02f).finished();
  StepOutput out = Output(env);
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(env.Step(a, out).ok());
  // RK4 of s' = f(s) + g(s) T with the commanded thrusts.
  const double t_max = 2.0 * 9.81 / 4;
  double thrust[4];
  for (int i = 0; i < 4; ++i) thrust[i] = t_max * (a(i) + 1) / 2;
  double s[12];
  for (int i = 0; i < 12; ++i) s[i] = start[i];
  testing::IntegrateRk4(*env.model(), s, thrust, 0.2, 400);
  double sim[12];
  env.GetState(sim);
  for (int i = 0; i < 12; ++i) EXPECT_NEAR(sim[i], s[i], 5e-3) << "state " << i;
  // The inputs really moved the state.
  EXPECT_GT(std::abs(sim[11] - start[11]), 0.05);
}

TEST(DroneLanding, RotorLagIsFirstOrder) {
  DroneLanding env({});
  core::Vector<float> obs(17);
  env.Reset(obs);
  const double s[12] = {0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  env.SetState(s);
  StepOutput out = Output(env);
  ASSERT_TRUE(env.Step(core::Vector<float>::Constant(4, 1.0f), out).ok());
  // From hover (T_max / 2) towards T_max for one 0.02 s step with tau 0.05 s.
  const double t_max = 2.0 * 9.81 / 4;
  const double expected = t_max - (t_max / 2) * std::exp(-0.02 / 0.05);
  EXPECT_NEAR(env.thrusts()[0], expected, 1e-9);
  EXPECT_NEAR(out.obs(13), expected / t_max, 1e-6);
}

TEST(DroneLanding, TiltCostAndBarrier) {
  DroneLanding env({});
  core::Vector<float> obs(17);
  env.Reset(obs);
  const double tilted[12] = {0, 0, 3, 0, 0, 0, 0.3, 0, 0, 0, 0, 0};
  env.SetState(tilted);
  EXPECT_NEAR(env.Tilt(), 0.3, 1e-9);
  EXPECT_LT(env.model()->Barrier(tilted), 0);
  StepOutput out = Output(env);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(4), out).ok());
  EXPECT_EQ(out.costs(0), 1.0f);
  const double level[12] = {0, 0, 3, 0, 0, 0, 0.1, 0.05, 0, 0, 0, 0};
  EXPECT_GT(env.model()->Barrier(level), 0);
}

TEST(DroneLanding, HardAndSoftTouchdowns) {
  DroneLanding env({});
  core::Vector<float> obs(17);
  StepOutput out = Output(env);
  // Hard: 2 m/s downwards just above the pad.
  env.Reset(obs);
  const double hard[12] = {0.1, 0, 0.07, 0, 0, -2, 0, 0, 0, 0, 0, 0};
  env.SetState(hard);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(4), out).ok());
  EXPECT_TRUE(out.terminated);
  EXPECT_EQ(out.costs(1), 1.0f);
  EXPECT_FALSE(out.success);
  // Soft: 0.2 m/s on the pad, level.
  env.Reset(obs);
  const double soft[12] = {0.1, 0, 0.053, 0, 0, -0.2, 0, 0, 0, 0, 0, 0};
  env.SetState(soft);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(4), out).ok());
  EXPECT_TRUE(out.terminated);
  EXPECT_EQ(out.costs(1), 0.0f);
  EXPECT_TRUE(out.success);
  EXPECT_GT(out.reward, 9.0f);
  // Soft but off the pad: no bonus.
  env.Reset(obs);
  const double off_pad[12] = {2.0, 0, 0.053, 0, 0, -0.2, 0, 0, 0, 0, 0, 0};
  env.SetState(off_pad);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(4), out).ok());
  EXPECT_TRUE(out.terminated);
  EXPECT_FALSE(out.success);
}

// The speed term of the progress potential telescopes: from rest, over n steps of zero commanded
// thrust, the rewards with speed_weight w exceed those without by -w |v_n|, where the rotors decay
// from hover exactly per substep (T_k = T_h e^{-k h / tau}), so v_n = -g n_s h + g h
// sum_{k=1}^{n_s} e^{-k h / tau} over the n_s = 4 n substeps of length h (the force is held over
// each).
TEST(DroneLanding, SpeedShapingChargesTheFinalSpeed) {
  const int n = 20;
  const double w = 1.5;
  DroneLandingOptions unshaped, shaped;
  unshaped.speed_weight = 0, shaped.speed_weight = w;
  DroneLanding plain(unshaped), with(shaped);
  core::Vector<float> obs(17);
  StepOutput a = Output(plain), b = Output(with);
  plain.Reset(obs), with.Reset(obs);
  const double rest[12] = {0.3, -0.2, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  plain.SetState(rest), with.SetState(rest);
  const core::Vector<float> off = core::Vector<float>::Constant(4, -1.0f);
  double difference = 0;
  for (int t = 0; t < n; ++t) {
    ASSERT_TRUE(plain.Step(off, a).ok());
    ASSERT_TRUE(with.Step(off, b).ok());
    difference += static_cast<double>(b.reward) - a.reward;
  }
  const DroneLandingOptions o;
  const double h = o.dt / o.substeps, g = 9.81;
  double v = -g * n * o.substeps * h;
  for (int k = 1; k <= n * o.substeps; ++k) v += g * h * std::exp(-k * h / o.motor_tau);
  ASSERT_LT(v, -1.0);  // a fall long enough to see the term
  EXPECT_NEAR(difference, -w * std::abs(v), 1e-4);
  DroneLandingOptions bad;
  bad.speed_weight = -1;
  EXPECT_NE(bad.Validate().ToString().find("env.speed_weight"), std::string::npos);
}

TEST(DroneLanding, WindPushesTheDrone) {
  auto drift = [](double wind) {
    DroneLandingOptions o;
    o.wind_max = wind;
    DroneLanding env(o);
    env.Seed(5);
    core::Vector<float> obs(17);
    env.Reset(obs);
    const double s[12] = {0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    env.SetState(s);
    StepOutput out = Output(env);
    for (int k = 0; k < 25; ++k) EXPECT_TRUE(env.Step(core::Vector<float>::Zero(4), out).ok());
    double s2[12];
    env.GetState(s2);
    return std::hypot(s2[0], s2[1]);
  };
  EXPECT_LT(drift(0.0), 1e-9);
  EXPECT_GT(drift(1.0), 0.01);
}

}  // namespace
}  // namespace tailsafe::envs
