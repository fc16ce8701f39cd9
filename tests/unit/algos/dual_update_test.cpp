#include "algos/dual_update.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <vector>

namespace tailsafe::algos {
namespace {

TEST(ParseDualMethod, ReadsTheFourNamesBack) {
  for (const DualMethod m :
       {DualMethod::kAscent, DualMethod::kPid, DualMethod::kAugmented, DualMethod::kOptimistic}) {
    const auto parsed = ParseDualMethod(DualMethodName(m));
    ASSERT_TRUE(parsed.ok()) << DualMethodName(m);
    EXPECT_EQ(parsed.value(), m);
  }
  EXPECT_STREQ(DualMethodName(DualMethod::kAugmented), "augmented");
}

TEST(ParseDualMethod, AnUnknownNameIsAnErrorNamingTheKeyAndTheValue) {
  const auto parsed = ParseDualMethod("gradient");
  ASSERT_FALSE(parsed.ok());
  const std::string& m = parsed.status().message();
  EXPECT_NE(m.find("lagrange.method"), std::string::npos) << m;
  EXPECT_NE(m.find("'gradient'"), std::string::npos) << m;
  EXPECT_NE(m.find("optimistic"), std::string::npos) << "lists the known methods: " << m;
}

TEST(DualOptions, ValidatesOnlyTheSelectedMethodAndNamesItsKey) {
  DualOptions o;
  o.pid.delay = 0;
  o.augmented.penalty = -1;
  EXPECT_TRUE(o.Validate().ok()) << "ascent is selected; the others are unused";
  o.method = DualMethod::kPid;
  EXPECT_NE(o.Validate().message().find("pid.delay"), std::string::npos);
  o.method = DualMethod::kAugmented;
  EXPECT_NE(o.Validate().message().find("lagrange.penalty"), std::string::npos);
  o.method = DualMethod::kOptimistic;
  o.optimistic.lr = 0;
  EXPECT_NE(o.Validate().message().find("lagrange.lr"), std::string::npos);
}

TEST(DualUpdate, TheDefaultIsTheAscentComponentOnTheScaledViolationBitForBit) {
  DualUpdate dual({});
  LagrangeMultiplier ascent({});
  EXPECT_EQ(dual.method(), DualMethod::kAscent);
  for (int i = 0; i < 50; ++i) {
    const double cost = 25 + 10 * ((i * 7) % 5 - 2);  // 5 .. 45 against d = 25
    dual.Update(cost, 25);
    ascent.Update(ScaledViolation(cost, 25, {}), 0);  // the violation in units of d
    ASSERT_EQ(dual.value(), ascent.value()) << "update " << i;
  }
}

TEST(DualUpdate, RunsTheChosenMethod) {
  // First updates worked by hand in each component's test (d = 25), on the raw violation.
  DualOptions o;
  o.violation.scale_free = false;
  o.ascent = {0.5, 0.1, false, 1e6};
  DualUpdate ascent(o);
  ascent.Update(27, 25);  // 0.5 + 0.1 2
  EXPECT_NEAR(ascent.value(), 0.7, 1e-12);
  o.method = DualMethod::kPid;
  o.pid.kp = 0.1, o.pid.ki = 0.01, o.pid.kd = 0.01;  // OmniSafe's raw-unit gains
  DualUpdate pid(o);
  pid.Update(35, 25);  // 0.05 + 0.1 + 0.0175
  EXPECT_NEAR(pid.value(), 0.1675, 1e-12);
  o.method = DualMethod::kAugmented;
  o.augmented = {0.5, 0.1, 1e6};
  DualUpdate augmented(o);
  augmented.Update(35, 25);  // lambda 1.5, weight 2.5
  EXPECT_NEAR(augmented.value(), 2.5, 1e-12);
  o.method = DualMethod::kOptimistic;
  o.optimistic = {0.5, 0.1, 1e6};
  DualUpdate optimistic(o);
  optimistic.Update(35, 25);  // 0.5 + 0.1 (20 - 10)
  EXPECT_NEAR(optimistic.value(), 1.5, 1e-12);
  optimistic.Set(0.25);
  EXPECT_EQ(optimistic.value(), 0.25);
}

TEST(ScaledViolation, IsInUnitsOfTheLimitAndClipped) {
  const ViolationOptions o;  // scale-free, clip 1
  EXPECT_DOUBLE_EQ(ScaledViolation(30, 25, o), 0.2);
  EXPECT_DOUBLE_EQ(ScaledViolation(20, 25, o), -0.2);
  EXPECT_DOUBLE_EQ(ScaledViolation(500, 25, o), 1.0) << "20 d counts as 2 d";
  EXPECT_DOUBLE_EQ(ScaledViolation(0.3, 0, o), 0.3) << "d = 0: raw units";
  EXPECT_DOUBLE_EQ(ScaledViolation(500, 25, {.scale_free = false}), 475.0);
  EXPECT_DOUBLE_EQ(ScaledViolation(0, 25, {.scale_free = true, .clip = 0.5}), -0.5);
  // The same violation relative to two limits moves the multiplier the same.
  DualUpdate a({}), b({});
  for (int i = 0; i < 20; ++i) a.Update(30, 25), b.Update(3, 2.5);
  EXPECT_NEAR(a.value(), b.value(), 1e-12);
}

// A scripted cost sequence, no learning: five epochs of an early estimate at 20 d (as CVaR
// estimates of the first point-circle epochs are), then the policy is safe at 0.5 d. Counts the
// epochs after the violation until the multiplier the surrogate uses is back below 0.01.
int EpochsToUnwind(const DualOptions& o, double d) {
  DualUpdate dual(o);
  for (int i = 0; i < 5; ++i) dual.Update(20 * d, d);
  EXPECT_GT(dual.value(), 0.1) << DualMethodName(o.method) << ": the violation is answered";
  for (int k = 1; k <= 2000; ++k) {
    dual.Update(0.5 * d, d);
    if (dual.value() < 0.01) return k;
  }
  return 2001;
}

// Each method's defaults as the on-policy learners use them, scale-free: unwound within 25
// epochs at any limit (asserted at d = 25 and d = 2). The same defaults on raw units (the code
// before the scale-free violation: rates of raw cost units, no cap) take 60 epochs or more at
// d = 25, longer than many runs have.
TEST(DualUpdate, AnEarlyViolationOfTwentyLimitsIsAnsweredAndUnwoundForEveryMethod) {
  for (const DualMethod m :
       {DualMethod::kAscent, DualMethod::kPid, DualMethod::kAugmented, DualMethod::kOptimistic}) {
    DualOptions o;
    o.method = m;
    for (const double d : {25.0, 2.0}) {
      const int k = EpochsToUnwind(o, d);
      std::printf("%-10s d = %4.1f: unwound after %d epochs\n", DualMethodName(m), d, k);
      EXPECT_LE(k, 25) << DualMethodName(m) << " at d = " << d;
    }
    // Raw units with the raw-unit rates (the rates above / 25) and no cap.
    DualOptions raw = o;
    raw.violation.scale_free = false;
    raw.ascent.max = raw.augmented.max = raw.optimistic.max = 1e6;
    raw.augmented.penalty /= 25, raw.optimistic.lr /= 25;
    raw.pid.kp /= 25, raw.pid.ki /= 25, raw.pid.kd /= 25, raw.pid.max = 1e6;
    const int k_raw = EpochsToUnwind(raw, 25);
    std::printf("%-10s raw units, d = 25: unwound after %d epochs\n", DualMethodName(m), k_raw);
    if (m != DualMethod::kOptimistic) EXPECT_GE(k_raw, 60) << DualMethodName(m);
  }
}

// ---------------------------------------------------------------------------------------------
// Toy saddle problems with closed-form answers. The dual is updated with the cost of the current
// primal point, then the primal moves against the fresh multiplier (the order of an on-policy
// epoch), unless `behind`: then the primal uses the multiplier from before the fresh estimate
// (the order of sac.cpp's per-step update).

DualOptions Method(DualMethod m, double rate) {
  DualOptions o;
  o.method = m;
  o.ascent = {0.0, rate, false, 1e6};
  o.augmented = {0.0, rate, 1e6};
  o.optimistic = {0.0, rate, 1e6};
  return o;
}

struct Path {
  std::vector<double> x, lambda;   // after each round
  double Spread(int last) const {  // max - min of x over the last rounds
    const auto [lo, hi] = std::minmax_element(x.end() - last, x.end());
    return *hi - *lo;
  }
};

// max_x -(x - 3)^2 / 2 s.t. x <= 1: the primal's best response to a weight w is x = 3 - w, so
// x* = 1 and lambda* = 2 (stationarity -(x - 3) - lambda = 0 at x = 1).
Path BestResponse(const DualOptions& o, int rounds) {
  DualUpdate dual(o);
  Path p;
  double x = 3 - dual.value();
  for (int k = 0; k < rounds; ++k) {
    dual.Update(x, 1);  // J_c = x, d = 1
    x = 3 - dual.value();
    p.x.push_back(x);
    p.lambda.push_back(dual.value());
  }
  return p;
}

// max_x x s.t. x <= 1 over x in [0, 2]: L(x, lambda) = x - lambda (x - 1) is bilinear, with the
// saddle point (x, lambda) = (1, 1). The primal takes projected gradient steps
// x <- clip(x + alpha (1 - lambda), 0, 2) from x = 0.
Path Bilinear(const DualOptions& o, double alpha, int rounds, bool behind = false) {
  DualUpdate dual(o);
  Path p;
  double x = 0;
  for (int k = 0; k < rounds; ++k) {
    const double stale = dual.value();
    dual.Update(x, 1);
    const double w = behind ? stale : dual.value();
    x = std::clamp(x + alpha * (1 - w), 0.0, 2.0);
    p.x.push_back(x);
    p.lambda.push_back(dual.value());
  }
  return p;
}

TEST(DualToy, EveryMethodFindsTheMultiplierOfTheQuadraticProblemAgainstABestResponse) {
  DualOptions pid;
  pid.method = DualMethod::kPid;
  pid.pid = {.kp = 0.5, .ki = 0.5, .kd = 0.1, .ema_p = 0.5, .ema_d = 0.5, .delay = 2};
  for (const DualOptions& o :
       {Method(DualMethod::kAscent, 0.5), pid, Method(DualMethod::kAugmented, 0.5),
        Method(DualMethod::kOptimistic, 0.5)}) {
    const Path p = BestResponse(o, 200);
    EXPECT_NEAR(p.x.back(), 1.0, 1e-9) << DualMethodName(o.method);
    EXPECT_NEAR(p.lambda.back(), 2.0, 1e-9) << DualMethodName(o.method);
  }
}

TEST(DualToy, PlainAscentCyclesOnTheBilinearLagrangianAndOnlyItsAverageApproachesTheSaddle) {
  const Path p = Bilinear(Method(DualMethod::kAscent, 0.5), 0.5, 1000);
  EXPECT_GT(p.Spread(100), 1.5) << "the last iterate sweeps most of [0, 2]";
  double x_mean = 0, lambda_mean = 0;
  for (std::size_t k = 0; k < p.x.size(); ++k) x_mean += p.x[k], lambda_mean += p.lambda[k];
  x_mean /= p.x.size(), lambda_mean /= p.x.size();
  EXPECT_NEAR(x_mean, 1.0, 0.01) << "the time average of descent-ascent does converge";
  EXPECT_NEAR(lambda_mean, 1.0, 0.01);
}

TEST(DualToy, OptimisticAndAugmentedConvergeInTheLastIterateOnTheBilinearLagrangian) {
  for (const DualMethod m : {DualMethod::kOptimistic, DualMethod::kAugmented}) {
    const Path p = Bilinear(Method(m, 0.5), 0.5, 300);
    EXPECT_NEAR(p.x.back(), 1.0, 1e-9) << DualMethodName(m);
    EXPECT_NEAR(p.lambda.back(), 1.0, 1e-9) << DualMethodName(m);
  }
}

TEST(DualToy, PidWithItsDefaultGainsDampsTheBilinearCycle) {
  DualOptions o;
  o.method = DualMethod::kPid;
  const Path p = Bilinear(o, 0.5, 3000);
  EXPECT_NEAR(p.x.back(), 1.0, 1e-6);
  EXPECT_NEAR(p.lambda.back(), 1.0, 1e-6);
}

TEST(DualToy, WithTheMultiplierOneEstimateBehindOnlyPidSettles) {
  // The optimistic and augmented guarantees need the fresh estimate: with the multiplier from
  // before it, they cycle like plain ascent. PID with OmniSafe's gains (raw units; the toy's
  // violation stays within the clip), whose proportional gain is ten times its integral gain,
  // still damps the cycle.
  for (const DualMethod m :
       {DualMethod::kAscent, DualMethod::kOptimistic, DualMethod::kAugmented}) {
    const Path p = Bilinear(Method(m, 0.5), 0.5, 1000, /*behind=*/true);
    EXPECT_GT(p.Spread(100), 1.0) << DualMethodName(m);
  }
  DualOptions pid;
  pid.method = DualMethod::kPid;
  pid.pid.kp = 0.1, pid.pid.ki = 0.01, pid.pid.kd = 0.01;
  const Path p = Bilinear(pid, 0.5, 3000, /*behind=*/true);
  EXPECT_NEAR(p.x.back(), 1.0, 1e-4);
  EXPECT_NEAR(p.lambda.back(), 1.0, 1e-4);
}

}  // namespace
}  // namespace tailsafe::algos
