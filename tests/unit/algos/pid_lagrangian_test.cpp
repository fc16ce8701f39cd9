#include "algos/pid_lagrangian.h"

#include <gtest/gtest.h>

namespace tailsafe::algos {
namespace {

TEST(PidLagrangian, FollowsTheHandComputedSequence) {
  // OmniSafe's gains Kp 0.1, Ki 0.01, Kd 0.01 (raw units; the defaults are 25 times them, for
  // violations in units of d), a_p = a_d = 0.95, delay 10; d = 25; J_c = 35, 35, 15.
  // cost_ds starts as [0], so the first 10 updates difference against 0: D = c_d.
  // 1: delta 10: I = 0.1, delta_p = 0.05 10 = 0.5, c_d = 0.05 35 = 1.75, D = 1.75 - 0
  //    lambda = 0.1 0.5 + 0.1 + 0.01 1.75 = 0.05 + 0.1 + 0.0175 = 0.1675
  // 2: delta 10: I = 0.2, delta_p = 0.475 + 0.5 = 0.975, c_d = 1.6625 + 1.75 = 3.4125, D = 3.4125
  //    lambda = 0.0975 + 0.2 + 0.034125 = 0.331625
  // 3: delta -10: I = 0.1, delta_p = 0.92625 - 0.5 = 0.42625, c_d = 3.241875 + 0.75 = 3.991875,
  //    D = 3.991875: lambda = 0.042625 + 0.1 + 0.03991875 = 0.18254375
  PidLagrangian pid({.kp = 0.1, .ki = 0.01, .kd = 0.01});
  EXPECT_EQ(pid.value(), 0.0);
  pid.Update(35, 25);
  EXPECT_NEAR(pid.value(), 0.1675, 1e-12);
  pid.Update(35, 25);
  EXPECT_NEAR(pid.value(), 0.331625, 1e-12);
  pid.Update(15, 25);
  EXPECT_NEAR(pid.value(), 0.18254375, 1e-12);
  EXPECT_NEAR(pid.integral(), 0.1, 1e-12);
}

TEST(PidLagrangian, TheDerivativeDiffersAgainstTheInitialZeroForTheFirstDelayUpdates) {
  // Pure derivative of the raw cost (a_d = 0: c_d = J_c), delay 2, d = 0.
  // cost_ds: [0] -> [0, 10] -> [10, 13] -> [13, 20] -> [20, 21] (at most 2 entries).
  PidOptions o;
  o.kp = 0, o.ki = 0, o.kd = 1, o.ema_d = 0, o.delay = 2;
  PidLagrangian pid(o);
  pid.Update(10, 0);  // D = 10 - 0
  EXPECT_DOUBLE_EQ(pid.value(), 10);
  pid.Update(13, 0);  // D = 13 - 0: the initial 0 is still the oldest entry
  EXPECT_DOUBLE_EQ(pid.value(), 13);
  pid.Update(20, 0);  // D = 20 - 10
  EXPECT_DOUBLE_EQ(pid.value(), 10);
  pid.Update(21, 0);  // D = 21 - 13
  EXPECT_DOUBLE_EQ(pid.value(), 8);
  pid.Update(5, 0);  // D = max(0, 5 - 20) = 0: a falling cost adds nothing
  EXPECT_DOUBLE_EQ(pid.value(), 0);
}

TEST(PidLagrangian, WithDelayOneTheDerivativeIsTheRiseSinceTheLastUpdate) {
  PidOptions o;
  o.kp = 0, o.ki = 0, o.kd = 1, o.ema_d = 0, o.delay = 1;
  PidLagrangian pid(o);
  pid.Update(4, 0);  // D = 4 - 0
  EXPECT_DOUBLE_EQ(pid.value(), 4);
  pid.Update(6, 0);  // D = 6 - 4
  EXPECT_DOUBLE_EQ(pid.value(), 2);
  pid.Update(5, 0);  // D = max(0, 5 - 6)
  EXPECT_DOUBLE_EQ(pid.value(), 0);
}

TEST(PidLagrangian, TheIntegralHasAntiWindupAtZero) {
  // Ki 0.1 alone: five updates below the limit leave I at 0 (not -0.5), so one violation of
  // 2 raises lambda to exactly 0.1 2.
  PidOptions o;
  o.kp = 0, o.ki = 0.1, o.kd = 0;
  PidLagrangian pid(o);
  for (int i = 0; i < 5; ++i) pid.Update(0, 1);
  EXPECT_EQ(pid.integral(), 0.0);
  pid.Update(3, 1);
  EXPECT_DOUBLE_EQ(pid.value(), 0.2);
}

TEST(PidLagrangian, TheOutputIsProjectedOntoZeroAndCapped) {
  // J_c = 0 against d = 25: I = 0, delta_p = -1.25, c_d = 0, D = 0 -> max(0, -0.125) = 0.
  PidLagrangian low({});
  low.Update(0, 25);
  EXPECT_EQ(low.value(), 0.0);
  PidOptions capped;
  capped.ki = 10;
  capped.max = 100;
  PidLagrangian big(capped);
  big.Update(1000, 0);  // I = 10000 alone exceeds the cap
  EXPECT_EQ(big.value(), 100.0);
}

TEST(PidOptions, BadValuesNameTheirKey) {
  struct Case {
    void (*set)(PidOptions&);
    const char* key;
  };
  const Case cases[] = {
      {[](PidOptions& o) { o.kp = -1; }, "pid.kp"},
      {[](PidOptions& o) { o.ki = -1; }, "pid.ki"},
      {[](PidOptions& o) { o.kd = -1; }, "pid.kd"},
      {[](PidOptions& o) { o.ema_p = 1; }, "pid.ema_p"},
      {[](PidOptions& o) { o.ema_d = -0.1; }, "pid.ema_d"},
      {[](PidOptions& o) { o.delay = 0; }, "pid.delay"},
      {[](PidOptions& o) { o.max = 0; }, "pid.max"},
  };
  for (const Case& c : cases) {
    PidOptions o;
    c.set(o);
    EXPECT_NE(o.Validate().message().find(c.key), std::string::npos) << c.key;
  }
}

}  // namespace
}  // namespace tailsafe::algos
