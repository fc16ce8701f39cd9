#include "envs/risky_bandit.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

namespace tailsafe::envs {
namespace {

// Mean and lower CVaR_0.1 of the reward, and mean and upper CVaR_0.1 of the cost, by Monte Carlo.
struct ArmStats {
  double reward_mean, reward_cvar, cost_mean, cost_cvar;
};

ArmStats Estimate(int arm, int n) {
  RiskyBandit env({});
  env.Seed(5);
  core::Vector<float> obs(1);
  StepOutput out;
  out.Resize(env.spec());
  std::vector<double> r, c;
  for (int i = 0; i < n; ++i) {
    env.Reset(obs);
    EXPECT_TRUE(env.Step(core::Vector<float>::Constant(1, static_cast<float>(arm)), out).ok());
    EXPECT_TRUE(out.terminated);
    r.push_back(out.reward);
    c.push_back(out.costs(0));
  }
  std::sort(r.begin(), r.end());
  std::sort(c.begin(), c.end());
  const int tail = n / 10;
  double rm = 0, cm = 0, rt = 0, ct = 0;
  for (int i = 0; i < n; ++i) rm += r[i] / n, cm += c[i] / n;
  for (int i = 0; i < tail; ++i) rt += r[i] / tail, ct += c[n - 1 - i] / tail;
  return {rm, rt, cm, ct};
}

TEST(RiskyBandit, RiskNeutralAndCvarOptimaDiffer) {
  const ArmStats safe = Estimate(0, 20000), risky = Estimate(1, 20000);
  EXPECT_NEAR(risky.reward_mean, 1.3, 0.05);
  EXPECT_NEAR(risky.cost_mean, 0.4, 0.02);
  EXPECT_GT(risky.reward_mean, safe.reward_mean);  // risk-neutral: arm 1
  EXPECT_LT(risky.reward_cvar, safe.reward_cvar);  // CVaR-averse: arm 0
  EXPECT_LT(risky.cost_mean, safe.cost_mean);      // E[c] <= 0.45 allows only arm 1
  EXPECT_GT(risky.cost_cvar, 1.0);                 // CVaR_0.1[c] <= 1 allows only arm 0
  EXPECT_LT(safe.cost_cvar, 1.0);
}

}  // namespace
}  // namespace tailsafe::envs
