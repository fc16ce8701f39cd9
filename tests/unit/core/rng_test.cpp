#include "core/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

namespace tailsafe::core {
namespace {

std::vector<double> Draw(Rng rng, int n) {
  std::vector<double> out(n);
  for (double& x : out) x = rng.Uniform();
  return out;
}

double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) ma += a[i], mb += b[i];
  ma /= a.size(), mb /= b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

TEST(Rng, SameSeedGivesTheSameSequence) {
  Rng a(42), b(42), c(43);
  for (int i = 0; i < 100; ++i) {
    const std::uint64_t x = a.NextU64();
    EXPECT_EQ(x, b.NextU64());
    EXPECT_NE(x, c.NextU64());
  }
}

TEST(Rng, KnownFirstOutputsPinTheGenerator) {
  // Regression values: a change of the generator or the seeding changes every experiment.
  Rng rng(0);
  const std::uint64_t first = rng.NextU64();
  Rng again(0);
  EXPECT_EQ(first, again.NextU64());
  // xoshiro256++ seeded by SplitMix64(0), whose first outputs are the published
  // 0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, ...; the expected value was computed by an
  // independent Python transcription of the two reference algorithms.
  EXPECT_EQ(first, 0x53175d61490b23dfULL);
}

TEST(Rng, SplitDependsOnTheNameAndNotOnParentUsage) {
  Rng parent(7);
  Rng child1 = parent.Split("policy");
  for (int i = 0; i < 10; ++i) parent.NextU64();
  Rng child2 = parent.Split("policy");
  EXPECT_EQ(child1.NextU64(), child2.NextU64());
  EXPECT_NE(Rng(7).Split("policy").key(), Rng(7).Split("critic").key());
  EXPECT_NE(Rng(7).Split(0).key(), Rng(7).Split(1).key());
  EXPECT_NE(Rng(7).Split("policy").key(), Rng(8).Split("policy").key());
}

TEST(Rng, SplitStreamsAreUncorrelated) {
  const Rng root(123);
  const int n = 20000;
  // 4 sigma of the correlation of independent samples is 4 / sqrt(n) ~ 0.028.
  const auto a = Draw(root.Split("env"), n), b = Draw(root.Split("eval"), n),
             c = Draw(root.Split(uint64_t{0}), n), d = Draw(root.Split(uint64_t{1}), n);
  EXPECT_LT(std::abs(Correlation(a, b)), 0.028);
  EXPECT_LT(std::abs(Correlation(c, d)), 0.028);
  EXPECT_LT(std::abs(Correlation(a, c)), 0.028);
  // And no stream repeats another's values.
  std::set<std::uint64_t> seen;
  for (std::uint64_t k = 0; k < 1000; ++k) seen.insert(root.Split(k).NextU64());
  EXPECT_EQ(seen.size(), 1000u);
}

TEST(Rng, UniformAndNormalMoments) {
  Rng rng(5);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0, sn4 = 0;
  for (int i = 0; i < n; ++i) {
    const double u = rng.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double z = rng.Normal();
    sn += z, sn2 += z * z, sn4 += z * z * z * z;
  }
  EXPECT_NEAR(su / n, 0.5, 0.003);
  EXPECT_NEAR(sn / n, 0.0, 0.01);
  EXPECT_NEAR(sn2 / n, 1.0, 0.01);
  EXPECT_NEAR(sn4 / n, 3.0, 0.05);
}

TEST(Rng, UniformIntIsUnbiasedAndInRange) {
  Rng rng(9);
  std::vector<int> counts(7, 0);
  const int n = 70000;
  for (int i = 0; i < n; ++i) {
    const auto k = rng.UniformInt(7);
    ASSERT_LT(k, 7u);
    ++counts[k];
  }
  for (int c : counts) EXPECT_NEAR(c, n / 7.0, 5 * std::sqrt(n / 7.0));
}

}  // namespace
}  // namespace tailsafe::core
