// `tailsafe pareto`'s computation on run records whose metrics are set by hand.
#include "experiments/runner/pareto.h"

#include <gtest/gtest.h>

#include "experiments/runner/errors.h"

namespace tailsafe::experiments {
namespace {

RunRecord Record(const std::string& algo, int seed, double ret, double cost) {
  RunRecord r;
  r.dir = "sweep/runs/algo=" + algo + "__s" + std::to_string(seed);
  r.options = {{"train.algo", algo}, {"train.seed", std::to_string(seed)}};
  r.metrics = {{"return_mean", ret}, {"cost_mean", cost}};
  return r;
}

TEST(Pareto, OnePointPerRunWithTheFrontAndItsHypervolume) {
  // Points (return, -cost): a (10, -5), b (6, -1), c (5, -4) dominated by b, d (2, 0).
  const std::vector<RunRecord> runs = {Record("a", 1, 10, 5), Record("b", 1, 6, 1),
                                       Record("c", 1, 5, 4), Record("d", 1, 2, 0)};
  ParetoRequest request;
  request.reference = {0, -10};
  const ParetoResult r = ComputePareto(runs, request);
  ASSERT_EQ(r.points.size(), 4u);
  EXPECT_EQ(r.points[0].label, "algo=a__s1");
  EXPECT_TRUE(r.points[0].on_front);
  EXPECT_TRUE(r.points[1].on_front);
  EXPECT_FALSE(r.points[2].on_front);
  EXPECT_TRUE(r.points[3].on_front);
  // Staircase against (0, -10): 10 x 5 + 6 x 4 + 2 x 1.
  EXPECT_DOUBLE_EQ(r.hypervolume, 76);
  EXPECT_FALSE(r.reference_is_nadir);
  const std::string text = FormatPareto(r);
  EXPECT_NE(text.find("front: 3 of 4 points; hypervolume 76"), std::string::npos) << text;
}

TEST(Pareto, AGroupsPointIsTheInterquartileMeanOfItsSeeds) {
  // Seeds 1-4 of one algorithm: returns 1, 2, 3, 100; the IQM drops one value of each quartile
  // (the middle two of four) -> 2.5, where the mean would be 26.5.
  std::vector<RunRecord> runs;
  const double returns[] = {1, 2, 3, 100};
  for (int s = 0; s < 4; ++s) runs.push_back(Record("ppo", s + 1, returns[s], 2));
  runs.push_back(Record("cpo", 1, 1, 0));
  ParetoRequest request;
  request.group_by = {"train.algo"};
  const ParetoResult r = ComputePareto(runs, request);
  ASSERT_EQ(r.points.size(), 2u);
  EXPECT_EQ(r.points[0].label, "ppo");
  EXPECT_EQ(r.points[0].runs, 4);
  EXPECT_DOUBLE_EQ(r.points[0].values[0], 2.5);
  EXPECT_DOUBLE_EQ(r.points[0].values[1], -2);
  // The nadir (1, -2): only the box of neither point has area, ppo at x = 2.5 has height 0.
  EXPECT_TRUE(r.reference_is_nadir);
  EXPECT_EQ(r.reference, (std::vector<double>{1, -2}));
  EXPECT_DOUBLE_EQ(r.hypervolume, 0);
}

TEST(Pareto, BadRequestsNameWhatIsWrong) {
  const std::vector<RunRecord> runs = {Record("a", 1, 10, 5)};
  ParetoRequest request;
  request.objectives = {"return_mean", "-violations"};
  try {
    ComputePareto(runs, request);
    FAIL() << "no error for a missing metric";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("no finite metric 'violations'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("algo=a__s1"), std::string::npos);
  }
  request.objectives = {"return_mean", "-cost_mean"};
  request.reference = {0};
  EXPECT_THROW(ComputePareto(runs, request), UsageError);
  request.reference = {};
  request.objectives = {"return_mean", "-"};
  EXPECT_THROW(ComputePareto(runs, request), UsageError);
}

}  // namespace
}  // namespace tailsafe::experiments
