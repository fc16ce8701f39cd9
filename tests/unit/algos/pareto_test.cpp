#include "algos/pareto.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace tailsafe::algos {
namespace {

using Points = std::vector<ObjectivePoint>;

// Deep Sea Treasure's true front as (treasure, -time to reach it): the fastest path to each
// treasure. Concave variant (Vamplew et al. 2011, treasures 1 ... 124) and the convex one
// (treasures 0.7 ... 23.7), same minimal times.
const std::vector<double> kTimes = {1, 3, 5, 7, 8, 9, 13, 14, 17, 19};
Points Front(const std::vector<double>& treasures) {
  Points out;
  for (std::size_t i = 0; i < treasures.size(); ++i) out.push_back({treasures[i], -kTimes[i]});
  return out;
}

TEST(Hypervolume, DeepSeaTreasureFronts) {
  // Worked by hand with the reference (0, -25): sum over the treasures ascending of
  // (t_i - t_{i-1}) (25 - time_i) = 24 + 22 + 20 + 36 + 51 + 128 + 96 + 286 + 192 + 300.
  const Points concave = Front({1, 2, 3, 5, 8, 16, 24, 50, 74, 124});
  EXPECT_NEAR(Hypervolume(concave, {0, -25}).value(), 1155, 1e-9);
  EXPECT_NEAR(HypervolumeWfg(concave, {0, -25}).value(), 1155, 1e-9);
  const Points convex = Front({0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7});
  EXPECT_NEAR(Hypervolume(convex, {0, -25}).value(), 401.8, 1e-9);
  EXPECT_NEAR(HypervolumeWfg(convex, {0, -25}).value(), 401.8, 1e-9);
}

TEST(Hypervolume, HandWorkedBoxes) {
  // Two overlapping boxes in 3-D: 2*1*1 + 1*2*1 - 1*1*1 = 3; a third point dominated by the
  // first adds nothing; a point on the reference's face adds nothing.
  const Points pts = {{2, 1, 1}, {1, 2, 1}, {1.5, 0.5, 0.5}, {0, 5, 5}};
  EXPECT_NEAR(Hypervolume(pts, {0, 0, 0}).value(), 3, 1e-12);
  EXPECT_NEAR(HypervolumeWfg(pts, {0, 0, 0}).value(), 3, 1e-12);
  // One objective: the best point's distance from the reference.
  EXPECT_DOUBLE_EQ(Hypervolume({{3}, {5}, {-1}}, {1}).value(), 4);
  // The unit hypercube in 5-D, twice.
  EXPECT_NEAR(Hypervolume({{1, 1, 1, 1, 1}, {1, 1, 1, 1, 1}}, {0, 0, 0, 0, 0}).value(), 1, 1e-12);
  EXPECT_DOUBLE_EQ(Hypervolume({}, {0, 0}).value(), 0);
}

// Inclusion-exclusion over every non-empty subset: the measure of a union of boxes [r, p] is
// sum_T (-1)^(|T|+1) prod_i (min_{p in T} p_i - r_i)^+. Exponential, independent of the sweeps.
double BruteForce(const Points& pts, const ObjectivePoint& r) {
  double total = 0;
  const std::size_t n = pts.size();
  for (unsigned mask = 1; mask < (1u << n); ++mask) {
    double v = 1;
    for (std::size_t i = 0; i < r.size(); ++i) {
      double lo = INFINITY;
      for (std::size_t k = 0; k < n; ++k)
        if (mask & (1u << k)) lo = std::min(lo, pts[k][i]);
      v *= std::max(0.0, lo - r[i]);
    }
    total += (__builtin_popcount(mask) % 2 ? 1 : -1) * v;
  }
  return total;
}

TEST(Hypervolume, MatchesInclusionExclusionOnRandomSets) {
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-1, 3);
  std::uniform_int_distribution<int> grid(-1, 3);
  for (int d = 2; d <= 5; ++d)
    for (int trial = 0; trial < 40; ++trial) {
      const int n = 1 + trial % 10;
      Points pts(n, ObjectivePoint(d));
      // Half the trials on an integer grid, so ties and equal coordinates occur.
      for (ObjectivePoint& p : pts)
        for (double& v : p) v = trial % 2 ? u(gen) : grid(gen);
      const ObjectivePoint r(d, -0.5);
      const double expected = BruteForce(pts, r);
      EXPECT_NEAR(Hypervolume(pts, r).value(), expected, 1e-9 * (1 + expected))
          << "d " << d << " trial " << trial;
      EXPECT_NEAR(HypervolumeWfg(pts, r).value(), expected, 1e-9 * (1 + expected))
          << "d " << d << " trial " << trial;
    }
}

TEST(Hypervolume, NamesTheBadPoint) {
  const auto wrong_dim = Hypervolume({{1, 2}, {1, 2, 3}}, {0, 0});
  ASSERT_FALSE(wrong_dim.ok());
  EXPECT_NE(wrong_dim.status().ToString().find("point 1 has 3 objectives"), std::string::npos)
      << wrong_dim.status().ToString();
  const auto nan = HypervolumeWfg({{1, NAN}}, {0, 0});
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().ToString().find("point 0"), std::string::npos);
  EXPECT_FALSE(Hypervolume({{1}}, {}).ok());
  EXPECT_FALSE(Hypervolume({{1}}, {INFINITY}).ok());
}

TEST(NonDominated, KeepsTheFrontInInputOrder) {
  const Points pts = {{1, 5}, {2, 2}, {3, 1}, {1, 5}, {2, 1}, {0, 6}, {3, 0}};
  // (2, 1) is dominated by (2, 2) and (3, 1); (3, 0) by (3, 1); the second (1, 5) is a copy.
  EXPECT_EQ(NonDominatedIndices(pts), (std::vector<std::size_t>{0, 1, 2, 5}));
  EXPECT_TRUE(Dominates({2, 2}, {2, 1}));
  EXPECT_FALSE(Dominates({2, 2}, {2, 2}));
  EXPECT_FALSE(Dominates({3, 0}, {0, 3}));
}

}  // namespace
}  // namespace tailsafe::algos
