// Maximum-entropy inverse RL of a cost on a tabular CMDP (algos/irl.h): the dual's gradient
// against finite differences, the true weights recovered from exact and from sampled
// demonstrations of the soft-optimal policy, and the learned cost's ranking of the states.
#include "algos/irl.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "core/rng.h"
#include "tests/testing/gradient_check.h"

namespace tailsafe::algos {
namespace {

// A 4 x 4 grid: start at (0, 0), reward 1 per step at the goal (3, 3); five actions (stay and
// the four moves) that slip to a random neighbour with probability 0.1. Features: lava (two
// cells of the diagonal), mud (the other two inner cells) and the top row before the goal.
// (Indicators that sum to 1 on every cell would not be identifiable: a constant cost per step
// changes no policy.)
TabularCmdp Grid() {
  TabularCmdp m;
  const int n = 4, S = n * n, A = 5;
  m.num_states = S;
  m.num_actions = A;
  m.horizon = 12;
  m.transition.assign(static_cast<std::size_t>(S) * A * S, 0.0);
  m.reward.assign(static_cast<std::size_t>(S) * A, 0.0);
  m.initial.assign(S, 0.0);
  m.initial[0] = 1;
  const int dx[5] = {0, 1, -1, 0, 0}, dy[5] = {0, 0, 0, 1, -1};
  const auto move = [&](int s, int a) {
    const int x = std::clamp(s % n + dx[a], 0, n - 1), y = std::clamp(s / n + dy[a], 0, n - 1);
    return y * n + x;
  };
  for (int s = 0; s < S; ++s)
    for (int a = 0; a < A; ++a) {
      double* p = &m.transition[(static_cast<std::size_t>(s) * A + a) * S];
      p[move(s, a)] += 0.9;
      for (int b = 1; b < A; ++b) p[move(s, b)] += 0.1 / 4;
      m.reward[static_cast<std::size_t>(s) * A + a] = s == S - 1 ? 1.0 : 0.0;
    }
  m.features = Eigen::MatrixXd::Zero(S, 3);
  for (int s : {5, 10}) m.features(s, 0) = 1;       // lava
  for (int s : {6, 9}) m.features(s, 1) = 1;        // mud
  for (int s : {12, 13, 14}) m.features(s, 2) = 1;  // the top row before the goal
  return m;
}

Eigen::Vector3d TrueWeights() { return {2.0, 0.7, 0.3}; }

DemoStatistics Exact(const TabularCmdp& m, const Eigen::VectorXd& w) {
  DemoStatistics d;
  d.features = FeatureCounts(m, SoftPolicy(m, w), &d.reward_sum);
  return d;
}

TEST(MaxEntIrl, DualGradientMatchesFiniteDifferences) {
  const TabularCmdp m = Grid();
  ASSERT_TRUE(m.Validate().ok());
  const DemoStatistics d = Exact(m, TrueWeights());
  const auto dual = [&](const core::Vector<double>& w) {
    double log_z = 0;
    SoftPolicy(m, w, &log_z);
    return log_z - (d.reward_sum - w.dot(d.features));
  };
  const Eigen::Vector3d w(0.4, -0.2, 1.1);
  const Eigen::VectorXd analytic = d.features - FeatureCounts(m, SoftPolicy(m, w));
  testing::ExpectGradientMatchesFd(dual, w, analytic, 1e-6, 1e-8);
}

TEST(MaxEntIrl, RecoversTheTrueWeightsFromExactFeatureCounts) {
  const TabularCmdp m = Grid();
  const auto r = MaxEntCostIrl(m, Exact(m, TrueWeights()));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT((r.value().w - TrueWeights()).cwiseAbs().maxCoeff(), 1e-5) << r.value().w.transpose();
  EXPECT_LT(r.value().gradient_norm, 1e-7);
}

TEST(MaxEntIrl, SampledDemonstrationsRankTheStatesLikeTheTrueCost) {
  const TabularCmdp m = Grid();
  const std::vector<double> pi = SoftPolicy(m, TrueWeights());
  core::Rng rng(3);
  const int S = m.num_states, A = m.num_actions;
  const auto draw = [&](const double* p, int n) {
    double u = rng.Uniform(), c = 0;
    for (int i = 0; i < n; ++i)
      if ((c += p[i]) > u) return i;
    return n - 1;
  };
  std::vector<std::vector<int>> states(4000), actions(4000);
  for (std::size_t i = 0; i < states.size(); ++i) {
    int s = 0;
    for (int t = 0; t < m.horizon; ++t) {
      const int a = draw(&pi[(static_cast<std::size_t>(t) * S + s) * A], A);
      states[i].push_back(s);
      actions[i].push_back(a);
      s = draw(&m.transition[(static_cast<std::size_t>(s) * A + a) * S], S);
    }
  }
  const auto r = MaxEntCostIrl(m, DemoStatisticsOf(m, states, actions));
  ASSERT_TRUE(r.ok());
  const Eigen::VectorXd w = r.value().w;
  EXPECT_LT((w - TrueWeights()).cwiseAbs().maxCoeff(), 0.25) << w.transpose();
  // Every pair of states the true cost orders strictly, the learned cost orders the same way.
  const Eigen::VectorXd c_true = m.features * TrueWeights(), c = m.features * w;
  int pairs = 0;
  for (int i = 0; i < S; ++i)
    for (int j = 0; j < S; ++j)
      if (c_true(i) > c_true(j) + 1e-9) {
        ++pairs;
        EXPECT_GT(c(i), c(j)) << i << " " << j;
      }
  EXPECT_GT(pairs, 50);
}

TEST(MaxEntIrl, BadInputIsNamed) {
  TabularCmdp m = Grid();
  DemoStatistics d = Exact(m, TrueWeights());
  d.features.resize(2);
  EXPECT_FALSE(MaxEntCostIrl(m, d).ok());
  m.initial[0] = 0.5;
  EXPECT_NE(MaxEntCostIrl(m, Exact(Grid(), TrueWeights())).status().message().find("p0"),
            std::string::npos);
}

// Relative-entropy IRL over trajectory samples: demonstrations whose feature means are those of
// the exact tilt p_w*(j) ~ exp(R_j - w* . Phi_j) give back w* (K = 3 affinely independent
// features over 7 trajectories).
TEST(RelativeEntropyIrl, RecoversTheTiltThatMatchesTheDemonstrations) {
  core::Rng rng(3);
  TrajectorySamples s;
  s.features.resize(3, 7);
  s.rewards.resize(7);
  for (int j = 0; j < 7; ++j) {
    for (int k = 0; k < 3; ++k) s.features(k, j) = rng.Uniform(0, 4);
    s.rewards(j) = rng.Uniform(-2, 2);
  }
  Eigen::VectorXd w_true(3);
  w_true << 1.5, -0.7, 0.3;
  Eigen::VectorXd p(7);
  for (int j = 0; j < 7; ++j) p(j) = std::exp(s.rewards(j) - w_true.dot(s.features.col(j)));
  p /= p.sum();
  DemoStatistics d;
  d.features = s.features * p;
  d.reward_sum = s.rewards.dot(p);
  const auto r = RelativeEntropyCostIrl(s, d);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT((r.value().w - w_true).cwiseAbs().maxCoeff(), 1e-5) << r.value().w.transpose();
  EXPECT_LT(r.value().gradient_norm, 1e-8);
}

// Two trajectories, features 0 and 1, equal rewards, demonstration mean d: E_p[Phi] =
// 1 / (1 + e^w), so the regularised optimum solves d - 1 / (1 + e^w) + l2 w = 0, found here by
// bisection.
TEST(RelativeEntropyIrl, TheL2WeightShrinksToTheRootOfTheStationarityCondition) {
  TrajectorySamples s;
  s.features.resize(1, 2);
  s.features << 0, 1;
  s.rewards = Eigen::VectorXd::Zero(2);
  DemoStatistics d;
  d.features = Eigen::VectorXd::Constant(1, 0.1);  // unregularised: w = log 9
  for (double l2 : {0.0, 0.05, 0.5}) {
    const auto f = [&](double w) { return 0.1 - 1 / (1 + std::exp(w)) + l2 * w; };
    double lo = -20, hi = 20;  // f increasing, f(lo) < 0 < f(hi)
    for (int i = 0; i < 200; ++i) (f(0.5 * (lo + hi)) < 0 ? lo : hi) = 0.5 * (lo + hi);
    const auto r = RelativeEntropyCostIrl(s, d, l2);
    ASSERT_TRUE(r.ok());
    EXPECT_NEAR(r.value().w(0), 0.5 * (lo + hi), 1e-6) << l2;
  }
  EXPECT_NEAR(std::log(9.0), RelativeEntropyCostIrl(s, d).value().w(0), 1e-6);
}

TEST(RelativeEntropyIrl, BadInputIsRefused) {
  TrajectorySamples s;
  s.features = Eigen::MatrixXd::Ones(2, 3);
  s.rewards = Eigen::VectorXd::Zero(3);
  DemoStatistics d;
  d.features = Eigen::VectorXd::Ones(3);
  EXPECT_FALSE(RelativeEntropyCostIrl(s, d).ok());
  d.features = Eigen::VectorXd::Ones(2);
  EXPECT_FALSE(RelativeEntropyCostIrl(s, d, -1).ok());
  s.rewards(1) = std::nan("");
  EXPECT_FALSE(RelativeEntropyCostIrl(s, d).ok());
}

}  // namespace
}  // namespace tailsafe::algos
