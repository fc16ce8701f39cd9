// The adaptive threshold of eq. 42 (algos/adaptive_threshold.h) on hand-computed sequences.
#include "algos/adaptive_threshold.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tailsafe::algos {
namespace {

TEST(AdaptiveThreshold, FixedScheduleIsTheLimitThroughout) {
  AdaptiveThreshold t(ThresholdOptions{}, 10);
  EXPECT_EQ(t.value(), 10);
  EXPECT_EQ(t.Update(0, 1, 0), 10);
  EXPECT_EQ(t.Update(500, 1, 0.5), 10);
}

TEST(AdaptiveThreshold, TightensWithTheReturnGainedInInitialSpreadsAndNeverLoosens) {
  ThresholdOptions o;
  o.schedule = ThresholdOptions::Schedule::kAdaptive;  // d0 = 4 d = 40, alpha = 0.5
  AdaptiveThreshold t(o, 10);
  EXPECT_EQ(t.value(), 40);
  EXPECT_DOUBLE_EQ(t.Update(10, 2, 0), 40);  // R_0 = 10, s_0 = 2, gap 0
  // R = 14: gap = (14 - 10) / 2 = 2, d = 40 exp(-1) (the deadline cap at 1% is 39.4).
  EXPECT_NEAR(t.Update(14, 5, 0.01), 40 * std::exp(-1.0), 1e-12);
  EXPECT_DOUBLE_EQ(t.gap(), 2);
  // A return drop keeps the tighter threshold.
  EXPECT_NEAR(t.Update(11, 5, 0.02), 40 * std::exp(-1.0), 1e-12);
  // R = 30: gap 10, 40 exp(-5) = 0.27 < d: the final limit.
  EXPECT_DOUBLE_EQ(t.Update(30, 5, 0.03), 10);
  EXPECT_DOUBLE_EQ(t.Update(10, 5, 0.04), 10);
}

// A return that never rises: the deadline cap d0 + (d - d0) f / f_d takes d_t to d by f_d = 1/2.
TEST(AdaptiveThreshold, TheDeadlineHoldsAStuckPolicyToTheLimit) {
  ThresholdOptions o;
  o.schedule = ThresholdOptions::Schedule::kAdaptive;
  AdaptiveThreshold t(o, 10);
  EXPECT_DOUBLE_EQ(t.Update(5, 1, 0), 40);
  EXPECT_DOUBLE_EQ(t.Update(5, 1, 0.25), 25);  // halfway to the deadline: 40 - 30 / 2
  EXPECT_DOUBLE_EQ(t.Update(5, 1, 0.5), 10);
  EXPECT_DOUBLE_EQ(t.Update(5, 1, 0.9), 10);
  o.deadline = 0;
  EXPECT_FALSE(o.Validate().ok());
}

TEST(AdaptiveThreshold, ExplicitStartAndASpreadFloor) {
  ThresholdOptions o;
  o.schedule = ThresholdOptions::Schedule::kAdaptive;
  o.initial = 100;
  o.alpha = 1;
  AdaptiveThreshold t(o, 25);
  // s_0 = 0: the floor 1e-3 |R_0| = 0.2; R = 200.2 is one floor above R_0 = 200.
  EXPECT_EQ(t.Update(200, 0, 0), 100);
  EXPECT_NEAR(t.Update(200.2, 0, 0), 100 * std::exp(-1.0), 1e-9);
  // d0 below the limit: the limit.
  o.initial = 5;
  AdaptiveThreshold low(o, 25);
  EXPECT_EQ(low.value(), 25);
  o.alpha = 0;
  EXPECT_FALSE(o.Validate().ok());
  o.alpha = 1, o.initial = -1;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace tailsafe::algos
