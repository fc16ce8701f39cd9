// The options and the front grid of mo-ppo-lag (algos/multi_objective.h); its learning is tested
// against front-bandit's closed form in tests/integration/multi_objective_learning_test.cpp.
#include "algos/multi_objective.h"

#include <gtest/gtest.h>

namespace tailsafe::algos {
namespace {

TEST(MoFrontWeights, IsTheSimplexLatticeWithTheFirstWeightDescending) {
  const auto two = MoFrontWeights(2, 3);
  ASSERT_EQ(two.size(), 3u);
  EXPECT_EQ(two[0], (std::vector<double>{1, 0}));
  EXPECT_EQ(two[1], (std::vector<double>{0.5, 0.5}));
  EXPECT_EQ(two[2], (std::vector<double>{0, 1}));
  // M = 3 with 2 divisions: C(2 + 2, 2) = 6 points, each on the simplex.
  const auto three = MoFrontWeights(3, 3);
  ASSERT_EQ(three.size(), 6u);
  EXPECT_EQ(three[0], (std::vector<double>{1, 0, 0}));
  EXPECT_EQ(three[5], (std::vector<double>{0, 0, 1}));
  for (const auto& w : three) EXPECT_DOUBLE_EQ(w[0] + w[1] + w[2], 1.0);
  // 11 points per edge of the 3-simplex: C(12, 2) = 66.
  EXPECT_EQ(MoFrontWeights(3, 11).size(), 66u);
}

TEST(MultiObjectiveOptions, NameWhatIsWrong) {
  MultiObjectiveOptions o;
  EXPECT_TRUE(o.Validate(2).ok());
  EXPECT_FALSE(o.Validate(0).ok());  // a task without reward channels
  o.weights = {0.2, 0.8};
  EXPECT_TRUE(o.Validate(2).ok());
  EXPECT_FALSE(o.Validate(3).ok());  // one weight per channel
  o.weights = {0.2, 0.7};
  EXPECT_NE(o.Validate(-1).message().find("sum to 1"), std::string::npos);
  o.weights = {-0.2, 1.2};
  EXPECT_FALSE(o.Validate(-1).ok());
  o.weights = {};
  EXPECT_EQ(o.Resolved(4), (std::vector<double>(4, 0.25)));
  o.front_points = 1;
  EXPECT_FALSE(o.Validate(2).ok());
}

}  // namespace
}  // namespace tailsafe::algos
