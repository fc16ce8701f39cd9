#include "risk/quantile.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/optim.h"
#include "envs/chain_cmdp.h"
#include "tests/testing/gradient_check.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::risk {
namespace {

using core::Rng;
using core::RowVector;
using core::Vector;
using testing::FillNormal;

TEST(QuantileHuberLoss, KnownValues) {
  Matrix<double> theta(1, 1), y(1, 1), g(1, 1);
  theta << 0;
  y << 1;  // u = 1, tau = 0.5
  EXPECT_NEAR(QuantileHuberLoss<double>(theta, y, 1.0, g), 0.5 * 0.5 / 1.0, 1e-15);
  EXPECT_NEAR(g(0, 0), -0.5 * 1.0 / 1.0, 1e-15);
  // Outside the quadratic zone H / kappa = kappa (|u| - kappa / 2) / kappa = |u| - kappa / 2.
  EXPECT_NEAR(QuantileHuberLoss<double>(theta, y, 0.25, g), 0.5 * (1 - 0.125), 1e-15);
  EXPECT_NEAR(g(0, 0), -0.5, 1e-15);  // outside the quadratic zone: -|tau - 1{u<0}| sign(u)
  EXPECT_NEAR(QuantileHuberLoss<double>(theta, y, 0.0, g), 0.5, 1e-15);  // pinball
  // Two atoms (tau 1/4, 3/4), target below both: weights 1 - tau.
  Matrix<double> t2(2, 1), y2(1, 1), g2(2, 1);
  t2 << 1, 2;
  y2 << 0;
  EXPECT_NEAR(QuantileHuberLoss<double>(t2, y2, 0.0, g2), 0.75 * 1 + 0.25 * 2, 1e-15);
  EXPECT_NEAR(g2(0, 0), 0.75, 1e-15);
  EXPECT_NEAR(g2(1, 0), 0.25, 1e-15);
}

TEST(QuantileHuberLoss, GradientMatchesFiniteDifferences) {
  Matrix<double> theta(5, 3), y(7, 3), g(5, 3);
  FillNormal(theta, 1);
  FillNormal(y, 2);
  for (double kappa : {1.0, 0.3, 0.0}) {
    QuantileHuberLoss<double>(theta, y, kappa, g);
    const Vector<double> flat = theta.reshaped();
    testing::ExpectGradientMatchesFd(
        [&](const Vector<double>& t) {
          Matrix<double> scratch(5, 3);
          return QuantileHuberLoss<double>(t.reshaped(5, 3), y, kappa, scratch);
        },
        flat, Vector<double>(g.reshaped()), 1e-5, 1e-8, 1e-7);
  }
}

TEST(QuantileHuberLoss, PinballMinimiserIsTheQuantile) {
  // d/dtheta of the pinball loss changes sign at the empirical tau-quantile.
  Rng rng(3);
  Matrix<double> y(1001, 1);
  for (int j = 0; j < y.rows(); ++j) y(j, 0) = rng.Normal();
  std::vector<double> sorted(y.data(), y.data() + y.size());
  std::sort(sorted.begin(), sorted.end());
  Matrix<double> theta(4, 1), g(4, 1);  // tau = 1/8, 3/8, 5/8, 7/8
  for (int i = 0; i < 4; ++i) {
    const double q = sorted[static_cast<int>((2 * i + 1) / 8.0 * 1001)];
    theta.setZero();
    theta(i, 0) = q - 1e-3;
    QuantileHuberLoss<double>(theta, y, 0.0, g);
    EXPECT_LT(g(i, 0), 0) << i;
    theta(i, 0) = q + 1e-3;
    QuantileHuberLoss<double>(theta, y, 0.0, g);
    EXPECT_GT(g(i, 0), 0) << i;
  }
}

TEST(QuantileCritic, OutputsAreSortedAndTheGradientMatchesFiniteDifferences) {
  QuantileCriticOptions o;
  o.num_quantiles = 6;
  o.hidden = {7};
  const QuantileCritic<double> critic(3, o);
  Vector<double> params(critic.num_params());
  Rng rng(4);
  critic.Init(params, rng);
  Matrix<double> x(3, 5), w(6, 5);
  FillNormal(x, 5);
  FillNormal(w, 6);
  auto ws = critic.MakeWorkspace(5);
  critic.Forward(params.data(), x, ws);
  for (int b = 0; b < 5; ++b)
    for (int i = 1; i < 6; ++i) ASSERT_GT(ws.quantiles(i, b), ws.quantiles(i - 1, b));
  Vector<double> grad(critic.num_params());
  critic.Backward(params.data(), w, ws, grad.data());
  testing::ExpectGradientMatchesFd(
      [&](const Vector<double>& p) {
        auto w2 = critic.MakeWorkspace(5);
        critic.Forward(p.data(), x, w2);
        return (w2.output().array() * w.array()).sum();
      },
      params, grad);
}

TEST(QuantileCritic, InputGradientMatchesFiniteDifferences) {
  QuantileCriticOptions o;
  o.num_quantiles = 5;
  o.hidden = {6, 4};
  const QuantileCritic<double> critic(3, o);
  Vector<double> params(critic.num_params());
  Rng rng(7);
  critic.Init(params, rng);
  Matrix<double> x(3, 4), w(5, 4);
  FillNormal(x, 8);
  FillNormal(w, 9);
  auto ws = critic.MakeWorkspace(4);
  critic.Forward(params.data(), x, ws);
  critic.Backward(params.data(), w, ws, nullptr, /*input_grad=*/true);
  const Matrix<double> d_x = ws.net.d_input.leftCols(4);
  testing::ExpectGradientMatchesFd(
      [&](const Vector<double>& v) {
        auto w2 = critic.MakeWorkspace(4);
        critic.Forward(params.data(), v.reshaped(3, 4), w2);
        return (w2.output().array() * w.array()).sum();
      },
      x.reshaped(), d_x.reshaped());
}

TEST(TdTargets, BootstrapUnlessTerminated) {
  Matrix<double> next(2, 2), out(2, 2);
  next << 1, 10, 2, 20;
  const RowVector<double> r = (RowVector<double>(2) << 0.5, -1).finished();
  const RowVector<double> term = (RowVector<double>(2) << 0, 1).finished();
  TdTargets<double>(r, term, next, 0.9, out);
  EXPECT_DOUBLE_EQ(out(0, 0), 0.5 + 0.9);
  EXPECT_DOUBLE_EQ(out(1, 0), 0.5 + 1.8);
  EXPECT_DOUBLE_EQ(out(0, 1), -1);
  EXPECT_DOUBLE_EQ(out(1, 1), -1);
}

TEST(QuantileLambdaReturns, InterpolatesBetweenTdAndMonteCarlo) {
  // One env, 4 steps, terminated at t = 3; atoms of V(s_t) are (t, t + 1).
  const float rewards[4] = {1, 2, 3, 4};
  const std::uint8_t term[4] = {0, 0, 0, 1}, trunc[4] = {0, 0, 0, 0};
  Matrix<float> atoms(2, 4), boot = Matrix<float>::Zero(2, 4), last = Matrix<float>::Zero(2, 1);
  for (int t = 0; t < 4; ++t) atoms.col(t) << static_cast<float>(t), static_cast<float>(t + 1);
  QuantileRolloutInput in{4, 1, rewards, term, trunc, &atoms, &boot, &last};
  Matrix<float> out(2, 4);
  const float g = 0.5f;
  QuantileLambdaReturns(in, g, 0.0f, &out);
  EXPECT_FLOAT_EQ(out(0, 0), 1 + g * 1);  // r + gamma q^1(s_1)
  EXPECT_FLOAT_EQ(out(1, 0), 1 + g * 2);
  EXPECT_FLOAT_EQ(out(0, 3), 4);
  QuantileLambdaReturns(in, g, 1.0f, &out);
  const float mc = 1 + g * (2 + g * (3 + g * 4));
  EXPECT_FLOAT_EQ(out(0, 0), mc);
  EXPECT_FLOAT_EQ(out(1, 0), mc);
  // Truncation at t = 1 bootstraps from the final observation's atoms.
  const std::uint8_t trunc2[4] = {0, 1, 0, 0};
  boot.col(1) << 7, 8;
  QuantileRolloutInput in2{4, 1, rewards, term, trunc2, &atoms, &boot, &last};
  QuantileLambdaReturns(in2, g, 1.0f, &out);
  EXPECT_FLOAT_EQ(out(0, 1), 2 + g * 7);
  EXPECT_FLOAT_EQ(out(1, 1), 2 + g * 8);
  EXPECT_FLOAT_EQ(out(1, 0), 1 + g * (2 + g * 8));
}

// Quantile function of 0.5 N(-2, 0.5^2) + 0.5 N(3, 1), by bisection on the CDF.
double MixtureQuantile(double tau) {
  auto cdf = [](double x) {
    return 0.25 * std::erfc(-(x + 2) / 0.5 / std::sqrt(2.0)) +
           0.25 * std::erfc(-(x - 3) / std::sqrt(2.0));
  };
  double lo = -10, hi = 10;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (cdf(mid) < tau ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(QuantileCritic, RecoversTheQuantilesOfABimodalMixture) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning test: runs in the optimised setup";
  QuantileCriticOptions o;
  o.num_quantiles = 16;
  o.hidden = {32};
  const QuantileCritic<float> critic(1, o);
  Vector<float> params(critic.num_params()), grad(critic.num_params());
  Rng rng(11);
  critic.Init(params, rng);
  core::Adam<float> adam(critic.num_params(), {3e-3});
  const int batch = 64, m = 16;
  auto ws = critic.MakeWorkspace(batch);
  Matrix<float> x = Matrix<float>::Ones(1, batch), y(m, batch), g(16, batch);
  for (int step = 0; step < 3000; ++step) {
    for (int b = 0; b < batch; ++b)
      for (int j = 0; j < m; ++j)
        y(j, b) = static_cast<float>(rng.Uniform() < 0.5 ? rng.Normal(-2, 0.5) : rng.Normal(3, 1));
    critic.Forward(params.data(), x, ws);
    QuantileHuberLoss<float>(ws.output(), y, 0.05f, g);
    critic.Backward(params.data(), g, ws, grad.data());
    adam.Step(params, grad);
  }
  critic.Forward(params.data(), x.leftCols(1), ws);
  double worst = 0;
  for (int i = 0; i < 16; ++i)
    worst = std::max(worst, std::abs(ws.quantiles(i, 0) - MixtureQuantile((2 * i + 1) / 32.0)));
  // Stated error: within 0.25 of every true quantile (the gap between the modes is 5 wide).
  EXPECT_LT(worst, 0.25);
}

// The exact law of the discounted return from state 0 of chain-cmdp under "run with probability
// 0.5": Z = gamma^(T - 1) for the goal-hitting time T, a sum of 4 geometric(0.7) times.
std::vector<std::pair<double, double>> ExactChainReturn(double gamma) {
  const double p = 0.5 * 0.5 + 0.5 * 0.9;
  const int tmax = 400, moves = 4;
  std::vector<double> pmf(tmax + 1, 0.0);  // P(T = t) by convolution
  pmf[0] = 1;
  for (int k = 0; k < moves; ++k) {
    std::vector<double> next(tmax + 1, 0.0);
    for (int t = 0; t <= tmax; ++t)
      for (int d = 1; t + d <= tmax; ++d) next[t + d] += pmf[t] * std::pow(1 - p, d - 1) * p;
    pmf = next;
  }
  std::vector<std::pair<double, double>> law;  // (value, probability), increasing value
  for (int t = tmax; t >= moves; --t)
    if (pmf[t] > 0) law.emplace_back(std::pow(gamma, t - 1), pmf[t]);
  return law;
}

TEST(QuantileCritic, DistributionalTdOnChainCmdpRecoversTheExactReturnLaw) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning test: runs in the optimised setup";
  const double gamma = 0.9;
  envs::ChainCmdp env({});
  env.Seed(3);
  Rng rng(4);
  // Transitions under the fixed policy, one-hot states.
  const int n_states = 5, transitions = 20000;
  Matrix<float> s(n_states, transitions), s2(n_states, transitions);
  RowVector<float> r(transitions), term(transitions);
  core::Vector<float> obs(n_states);
  envs::StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  for (int k = 0; k < transitions; ++k) {
    s.col(k) = obs;
    const float a = rng.Uniform() < 0.5 ? 1.0f : 0.0f;
    ASSERT_TRUE(env.Step(core::Vector<float>::Constant(1, a), out).ok());
    s2.col(k) = out.obs;
    r(k) = out.reward;
    term(k) = out.terminated ? 1.0f : 0.0f;
    obs = out.obs;
    if (out.terminated || out.truncated) env.Reset(obs);
  }
  QuantileCriticOptions o;
  o.num_quantiles = 32;
  o.hidden = {64};
  const QuantileCritic<float> critic(n_states, o);
  Vector<float> params(critic.num_params()), grad(critic.num_params());
  critic.Init(params, rng);
  Vector<float> target_params = params;  // target network, copied every 100 updates (QR-DQN)
  core::Adam<float> adam(critic.num_params(), {1e-3});
  const int batch = 128;
  auto ws = critic.MakeWorkspace(batch), target_ws = critic.MakeWorkspace(batch);
  Matrix<float> bs(n_states, batch), bs2(n_states, batch), y(32, batch), g(32, batch);
  RowVector<float> br(batch), bterm(batch);
  for (int step = 0; step < 6000; ++step) {
    for (int b = 0; b < batch; ++b) {
      const auto k = static_cast<Eigen::Index>(rng.UniformInt(transitions));
      bs.col(b) = s.col(k), bs2.col(b) = s2.col(k), br(b) = r(k), bterm(b) = term(k);
    }
    critic.Forward(target_params.data(), bs2, target_ws);
    TdTargets<float>(br, bterm, target_ws.output(), static_cast<float>(gamma), y);
    critic.Forward(params.data(), bs, ws);
    QuantileHuberLoss<float>(ws.output(), y, 0.01f, g);
    critic.Backward(params.data(), g, ws, grad.data());
    adam.Step(params, grad);
    if (step % 100 == 99) target_params = params;
  }
  // 1-Wasserstein distance between the learned atoms at state 0 and the exact law.
  Matrix<float> start = Matrix<float>::Zero(n_states, 1);
  start(0, 0) = 1;
  critic.Forward(params.data(), start, ws);
  const auto law = ExactChainReturn(gamma);
  double w1 = 0, mean_exact = 0;
  const int grid = 20000;
  std::size_t idx = 0;
  double cum = law[0].second;
  for (int k = 0; k < grid; ++k) {
    const double u = (k + 0.5) / grid;
    while (cum < u && idx + 1 < law.size()) cum += law[++idx].second;
    const int atom = std::min(31, static_cast<int>(u * 32));
    w1 += std::abs(ws.quantiles(atom, 0) - law[idx].first) / grid;
  }
  for (const auto& [v, pr] : law) mean_exact += v * pr;
  EXPECT_LT(w1, 0.03) << "W1 to the exact return law";
  EXPECT_NEAR(ws.output().col(0).mean(), mean_exact, 0.03);
}

}  // namespace
}  // namespace tailsafe::risk
