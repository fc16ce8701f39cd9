#include "algos/lagrange.h"

#include <gtest/gtest.h>

namespace tailsafe::algos {
namespace {

TEST(LagrangeMultiplier, RisesWhileCostExceedsTheLimitAndDecaysToZero) {
  for (bool adam : {false, true}) {
    LagrangeMultiplier m({0.0, 0.05, adam, 1e6});
    double previous = m.value();
    for (int i = 0; i < 20; ++i) {
      m.Update(40.0, 25.0);
      EXPECT_GT(m.value(), previous) << "adam " << adam << " step " << i;
      previous = m.value();
    }
    for (int i = 0; i < 2000; ++i) m.Update(10.0, 25.0);
    EXPECT_EQ(m.value(), 0.0) << "projected onto lambda >= 0";
  }
  // Plain ascent moves by exactly lr (J_c - d).
  LagrangeMultiplier plain({0.5, 0.1, false, 1e6});
  plain.Update(27.0, 25.0);
  EXPECT_DOUBLE_EQ(plain.value(), 0.7);
}

TEST(PidLagrangian, FollowsTheHandComputedSequence) {
  // Kp 0.1, Ki 0.01, Kd 0.01, EMA 0.95, delay 10, d = 25; J_c = 35, 35, 15.
  // 1: I = 0.1, delta_p = 0.5, c_d = 1.75, D = 0 -> 0.05 + 0.1 = 0.15
  // 2: I = 0.2, delta_p = 0.975, c_d = 3.4125, D = 3.4125 - 1.75 -> 0.0975 + 0.2 + 0.016625
  // 3: I = 0.1, delta_p = 0.42625, c_d = 3.991875, D = 3.991875 - 1.75 -> 0.042625 + 0.1 + 0.02241875
  PidLagrangian pid({});
  pid.Update(35, 25);
  EXPECT_NEAR(pid.value(), 0.15, 1e-12);
  pid.Update(35, 25);
  EXPECT_NEAR(pid.value(), 0.314125, 1e-12);
  pid.Update(15, 25);
  EXPECT_NEAR(pid.value(), 0.16504375, 1e-12);
  EXPECT_NEAR(pid.integral(), 0.1, 1e-12);
}

TEST(PidLagrangian, DerivativeUsesTheDelayedCostAndLambdaStaysInRange) {
  PidOptions o;
  o.kp = 0, o.ki = 0, o.kd = 1, o.ema_d = 0, o.delay = 2;  // pure derivative of the raw cost
  PidLagrangian pid(o);
  pid.Update(10, 0);  // no history: D = 0
  EXPECT_DOUBLE_EQ(pid.value(), 0);
  pid.Update(13, 0);  // D = 13 - 10
  EXPECT_DOUBLE_EQ(pid.value(), 3);
  pid.Update(20, 0);  // D = 20 - 10 (two updates back)
  EXPECT_DOUBLE_EQ(pid.value(), 10);
  pid.Update(21, 0);  // D = 21 - 13
  EXPECT_DOUBLE_EQ(pid.value(), 8);
  pid.Update(5, 0);   // falling cost: the derivative term is clipped at 0
  EXPECT_DOUBLE_EQ(pid.value(), 0);
  PidOptions capped;
  capped.ki = 10;
  capped.max = 100;
  PidLagrangian big(capped);
  for (int i = 0; i < 10; ++i) big.Update(1000, 0);
  EXPECT_DOUBLE_EQ(big.value(), 100);
}

}  // namespace
}  // namespace tailsafe::algos
