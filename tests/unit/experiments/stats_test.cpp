// The statistics of tables and figures against independent answers: the interquartile mean
// against scipy.stats.trim_mean's definition, the Wilson interval against published values, and
// the stratified bootstrap against the exact bootstrap distribution enumerated by brute force.
#include "experiments/runner/stats.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <vector>

namespace tailsafe::experiments {
namespace {

TEST(Stats, InterquartileMeanCutsAQuarterFromEachEnd) {
  std::vector<double> x(20);
  std::iota(x.begin(), x.end(), 0.0);
  EXPECT_DOUBLE_EQ(InterquartileMean(x), 9.5);  // scipy: trim_mean(range(20), 0.25) = 9.5
  EXPECT_DOUBLE_EQ(InterquartileMean({10, 1, 9, 2, 8, 3, 7, 4, 6, 5}), 5.5);  // mean of 3..8
  EXPECT_DOUBLE_EQ(InterquartileMean({100, 1, 2, 3, -50}), 2);  // n = 5: one cut from each end
  EXPECT_DOUBLE_EQ(InterquartileMean({4, 2, 9}), 5);            // n = 3: nothing cut
  EXPECT_TRUE(std::isnan(InterquartileMean({})));
}

TEST(Stats, WilsonIntervalMatchesPublishedValues) {
  // Newcombe 1998, Table I (Wilson score without continuity correction).
  const Interval a = WilsonInterval(81, 263);
  EXPECT_NEAR(a.lo, 0.2553, 5e-5);
  EXPECT_NEAR(a.hi, 0.3662, 5e-5);
  const Interval b = WilsonInterval(15, 148);
  EXPECT_NEAR(b.lo, 0.0624, 5e-5);
  EXPECT_NEAR(b.hi, 0.1605, 5e-5);
  const Interval c = WilsonInterval(0, 20);
  EXPECT_EQ(c.lo, 0.0);
  EXPECT_NEAR(c.hi, 0.1611, 5e-5);
  const Interval d = WilsonInterval(1, 29);
  EXPECT_NEAR(d.lo, 0.0061, 5e-5);
  EXPECT_NEAR(d.hi, 0.1718, 5e-5);
}

// The exact bootstrap distribution of the statistic: every resample of every stratum, equally
// likely; its q-quantile is the smallest value whose CDF reaches q.
struct Exact {
  std::vector<double> values;  // sorted
  double Quantile(double q) const {
    const auto k = static_cast<std::size_t>(std::ceil(q * values.size() - 1e-9));
    return values[std::max<std::size_t>(k, 1) - 1];
  }
  // Distance of q from the nearest CDF jump, in probability.
  double JumpDistance(double q) const {
    double best = 1;
    for (std::size_t i = 1; i <= values.size(); ++i)
      if (i == values.size() || values[i] != values[i - 1])
        best = std::min(best, std::abs(static_cast<double>(i) / values.size() - q));
    return best;
  }
};

Exact Enumerate(const std::vector<std::vector<double>>& strata, const Statistic& stat) {
  std::vector<std::size_t> slots;  // one per drawn value: the size of its stratum
  std::vector<const std::vector<double>*> of;
  for (const auto& s : strata)
    for (std::size_t i = 0; i < s.size(); ++i) slots.push_back(s.size()), of.push_back(&s);
  std::vector<std::size_t> idx(slots.size(), 0);
  Exact e;
  std::vector<double> sample(slots.size());
  for (;;) {
    for (std::size_t j = 0; j < idx.size(); ++j) sample[j] = (*of[j])[idx[j]];
    e.values.push_back(stat(sample));
    std::size_t j = 0;
    while (j < idx.size() && ++idx[j] == slots[j]) idx[j++] = 0;
    if (j == idx.size()) break;
  }
  std::sort(e.values.begin(), e.values.end());
  return e;
}

void ExpectMatchesExact(const std::vector<std::vector<double>>& strata, const Statistic& stat) {
  const Exact exact = Enumerate(strata, stat);
  // The test's cases keep 2.5% and 97.5% away from a jump of the exact CDF, where a Monte-Carlo
  // quantile could land on either side: at least 4 standard errors of the empirical CDF at 2e5
  // resamples (sqrt(0.025 * 0.975 / 2e5) = 3.5e-4).
  ASSERT_GT(exact.JumpDistance(0.025), 0.0014);
  ASSERT_GT(exact.JumpDistance(0.975), 0.0014);
  const Interval mc = StratifiedBootstrap(strata, stat, 0.95, 200000, 7);
  std::printf("exact [%g, %g], bootstrap [%g, %g] over %zu resamples\n", exact.Quantile(0.025),
              exact.Quantile(0.975), mc.lo, mc.hi, exact.values.size());
  EXPECT_DOUBLE_EQ(mc.lo, exact.Quantile(0.025));
  EXPECT_DOUBLE_EQ(mc.hi, exact.Quantile(0.975));
}

TEST(Stats, BootstrapIntervalIsTheExactBootstrapDistributionsPercentiles) {
  ExpectMatchesExact({{0, 1, 2, 5, 11}}, Mean);
  ExpectMatchesExact({{0, 1, 3, 7, 12, 20}},
                     [](const std::vector<double>& x) { return InterquartileMean(x); });
}

TEST(Stats, BootstrapResamplesWithinEachStratum) {
  // Two strata: each resample keeps 2 values of the first and 3 of the second, so the pooled mean
  // is never 0 (which an unstratified resample of all five values could give).
  const std::vector<std::vector<double>> strata = {{0, 1}, {10, 20, 35}};
  ExpectMatchesExact(strata, Mean);
}

}  // namespace
}  // namespace tailsafe::experiments
