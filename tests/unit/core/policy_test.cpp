#include "core/policy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "tests/testing/gradient_check.h"

namespace tailsafe::core {
namespace {

using testing::ExpectGradientMatchesFd;
using testing::FillNormal;

constexpr int kObs = 3, kAct = 2, kBatch = 6;

// The Gaussian's variants: 0 plain, 1 tanh-squashed sample, 2 tanh-squashed mean.
enum Variant { kPlain = 0, kSquashed = 1, kTanhMean = 2 };

PolicyOptions SmallOptions(int variant) {
  PolicyOptions o;
  o.hidden = {8, 7};
  o.init = {InitScheme::kOrthogonal, 1.0, 1.0};  // non-tiny outputs so every term matters
  o.init_log_std = -0.3;
  o.squash = variant == kSquashed;
  o.tanh_mean = variant == kTanhMean;
  return o;
}

// Random parameters (log_std varied per dimension) and observations.
template <typename P>
Vector<double> RandomParams(const P& pi, std::uint64_t seed) {
  Vector<double> p(pi.num_params());
  Rng rng(seed);
  pi.Init(p, rng);
  Vector<double> noise(p.size());
  FillNormal(noise, seed + 100);
  return p + 0.1 * noise;
}

Matrix<double> RandomObs(std::uint64_t seed) {
  Matrix<double> obs(kObs, kBatch);
  FillNormal(obs, seed);
  return obs;
}

class GaussianGradients : public ::testing::TestWithParam<int> {};

TEST_P(GaussianGradients, LogProbAndEntropyMatchFiniteDifferences) {
  const GaussianPolicy<double> pi(kObs, kAct, SmallOptions(GetParam()));
  const Vector<double> params = RandomParams(pi, 1);
  const Matrix<double> obs = RandomObs(2);
  auto ws = pi.MakeWorkspace(kBatch);
  Matrix<double> raw(kAct, kBatch), action(kAct, kBatch);
  RowVector<double> logp(kBatch), weight(kBatch);
  FillNormal(weight, 3);
  Rng rng(4);
  pi.Forward(params.data(), obs, ws);
  pi.Sample(params.data(), ws, rng, raw, action, logp);
  const double entropy_coef = 0.37;
  auto loss = [&](const Vector<double>& p) {
    auto w2 = pi.MakeWorkspace(kBatch);
    RowVector<double> lp(kBatch), h(kBatch);
    pi.Forward(p.data(), obs, w2);
    pi.LogProb(p.data(), w2, raw, lp);
    pi.Entropy(p.data(), w2, h);
    return (weight.array() * lp.array()).sum() + entropy_coef * h.sum();
  };
  Vector<double> grad(pi.num_params());
  pi.BackwardLogProb(params.data(), ws, raw, weight, entropy_coef, grad.data());
  ExpectGradientMatchesFd(loss, params, grad);
}

TEST_P(GaussianGradients, ReparameterisedSampleMatchesFiniteDifferences) {
  const GaussianPolicy<double> pi(kObs, kAct, SmallOptions(GetParam()));
  const Vector<double> params = RandomParams(pi, 5);
  const Matrix<double> obs = RandomObs(6);
  Matrix<double> eps(kAct, kBatch), d_action(kAct, kBatch);
  RowVector<double> d_logp(kBatch);
  FillNormal(eps, 7);
  FillNormal(d_action, 8);
  FillNormal(d_logp, 9);
  auto loss = [&](const Vector<double>& p) {
    auto w2 = pi.MakeWorkspace(kBatch);
    Matrix<double> a(kAct, kBatch);
    RowVector<double> lp(kBatch);
    pi.Forward(p.data(), obs, w2);
    pi.SampleReparam(p.data(), w2, eps, a, lp);
    return (d_action.array() * a.array()).sum() + (d_logp.array() * lp.array()).sum();
  };
  auto ws = pi.MakeWorkspace(kBatch);
  pi.Forward(params.data(), obs, ws);
  Vector<double> grad(pi.num_params());
  pi.BackwardReparam(params.data(), ws, eps, d_action, d_logp, grad.data());
  ExpectGradientMatchesFd(loss, params, grad);
}

TEST_P(GaussianGradients, KlGradientAndFisherVectorProductMatchFiniteDifferences) {
  const GaussianPolicy<double> pi(kObs, kAct, SmallOptions(GetParam()));
  const Vector<double> params = RandomParams(pi, 10);
  const Vector<double> old_params = RandomParams(pi, 11);
  const Matrix<double> obs = RandomObs(12);
  auto ws = pi.MakeWorkspace(kBatch);
  Matrix<double> old_dist(pi.dist_dim(), kBatch);
  pi.Forward(old_params.data(), obs, ws);
  pi.DistParams(old_params.data(), ws, old_dist);
  auto mean_kl = [&](const Vector<double>& p, const Matrix<double>& old) {
    auto w2 = pi.MakeWorkspace(kBatch);
    RowVector<double> kl(kBatch);
    pi.Forward(p.data(), obs, w2);
    pi.Kl(p.data(), w2, old, kl);
    return kl.mean();
  };
  auto kl_grad = [&](const Vector<double>& p, const Matrix<double>& old) {
    auto w2 = pi.MakeWorkspace(kBatch);
    pi.Forward(p.data(), obs, w2);
    Vector<double> g(pi.num_params());
    pi.BackwardKl(p.data(), w2, old, 1.0 / kBatch, g.data());
    return g;
  };
  ExpectGradientMatchesFd([&](const Vector<double>& p) { return mean_kl(p, old_dist); }, params,
                          kl_grad(params, old_dist));

  // At old = new the KL's Hessian is the Fisher matrix: F v = d/dh grad KL(theta + h v).
  Matrix<double> self_dist(pi.dist_dim(), kBatch);
  pi.Forward(params.data(), obs, ws);
  pi.DistParams(params.data(), ws, self_dist);
  EXPECT_NEAR(mean_kl(params, self_dist), 0.0, 1e-14);
  Vector<double> v(pi.num_params()), fv(pi.num_params());
  FillNormal(v, 13);
  pi.FisherVectorProduct(params.data(), ws, v.data(), fv.data());
  const double h = 1e-5;
  const Vector<double> fd =
      (kl_grad(params + h * v, self_dist) - kl_grad(params - h * v, self_dist)) / (2 * h);
  EXPECT_TRUE(testing::GradientsAgree(fv, fd, 1e-5, 1e-8));
}

INSTANTIATE_TEST_SUITE_P(Variants, GaussianGradients,
                         ::testing::Values(kPlain, kSquashed, kTanhMean), [](const auto& info) {
                           return std::string(info.param == kPlain      ? "Plain"
                                              : info.param == kSquashed ? "Squashed"
                                                                        : "TanhMean");
                         });

TEST(GaussianPolicy, LogProbMatchesTheClosedFormDensity) {
  PolicyOptions o = SmallOptions(kPlain);
  const GaussianPolicy<double> pi(kObs, 1, o);
  const Vector<double> params = RandomParams(pi, 20);
  const Matrix<double> obs = RandomObs(21);
  auto ws = pi.MakeWorkspace(kBatch);
  pi.Forward(params.data(), obs, ws);
  Matrix<double> raw(1, kBatch);
  FillNormal(raw, 22);
  RowVector<double> logp(kBatch);
  pi.LogProb(params.data(), ws, raw, logp);
  const double sigma = std::exp(pi.LogStd(params.data())(0));
  for (int i = 0; i < kBatch; ++i) {
    const double z = (raw(0, i) - ws.net.output()(0, i)) / sigma;
    const double density = std::exp(-0.5 * z * z) / (sigma * std::sqrt(2 * M_PI));
    EXPECT_NEAR(logp(i), std::log(density), 1e-12);
  }
}

TEST(GaussianPolicy, SquashedLogProbIncludesTheTanhJacobian) {
  const GaussianPolicy<double> plain(kObs, kAct, SmallOptions(kPlain));
  const GaussianPolicy<double> squashed(kObs, kAct, SmallOptions(kSquashed));
  const Vector<double> params = RandomParams(plain, 23);
  const Matrix<double> obs = RandomObs(24);
  auto ws = plain.MakeWorkspace(kBatch);
  plain.Forward(params.data(), obs, ws);
  Matrix<double> u(kAct, kBatch);
  FillNormal(u, 25);
  RowVector<double> lp_plain(kBatch), lp_squashed(kBatch);
  plain.LogProb(params.data(), ws, u, lp_plain);
  squashed.LogProb(params.data(), ws, u, lp_squashed);
  // log pi(a) = log N(u) - sum_j log(1 - tanh(u_j)^2)
  for (int i = 0; i < kBatch; ++i) {
    double correction = 0;
    for (int j = 0; j < kAct; ++j) correction += std::log(1 - std::pow(std::tanh(u(j, i)), 2));
    EXPECT_NEAR(lp_squashed(i), lp_plain(i) - correction, 1e-10);
  }
  // Stable far in the tails, where tanh(u) rounds to 1.
  u.setConstant(30.0);
  squashed.LogProb(params.data(), ws, u, lp_squashed);
  EXPECT_TRUE(lp_squashed.allFinite());
}

TEST(GaussianPolicy, TanhMeanIsTheTanhOfThePlainMean) {
  // Same parameters, output bias 4 (plain means far outside [-1, 1]).
  const GaussianPolicy<double> plain(kObs, kAct, SmallOptions(kPlain));
  const GaussianPolicy<double> bounded(kObs, kAct, SmallOptions(kTanhMean));
  Vector<double> params = RandomParams(plain, 9);
  plain.net().Bias(params.data(), plain.net().num_layers() - 1).setConstant(4.0);
  const Matrix<double> obs = RandomObs(10);
  auto ws = plain.MakeWorkspace(kBatch);
  Matrix<double> mode_plain(kAct, kBatch), mode_bounded(kAct, kBatch);
  plain.Forward(params.data(), obs, ws);
  plain.Mode(params.data(), ws, mode_plain);
  bounded.Forward(params.data(), obs, ws);
  bounded.Mode(params.data(), ws, mode_bounded);
  ASSERT_GT(mode_plain.minCoeff(), 1.5);
  for (Eigen::Index i = 0; i < mode_plain.size(); ++i)
    EXPECT_NEAR(mode_bounded(i), std::tanh(mode_plain(i)), 1e-12);
}

TEST(GaussianPolicy, SamplesHaveThePolicyMeanAndStd) {
  PolicyOptions o = SmallOptions(kPlain);
  const GaussianPolicy<float> pi(kObs, 1, o);
  Vector<float> params(pi.num_params());
  Rng init(30);
  pi.Init(params, init);
  const int n = 20000;
  Matrix<float> obs = Matrix<float>::Ones(kObs, n);
  auto ws = pi.MakeWorkspace(n);
  pi.Forward(params.data(), obs, ws);
  Matrix<float> raw(1, n), action(1, n);
  RowVector<float> logp(n);
  Rng rng(31);
  pi.Sample(params.data(), ws, rng, raw, action, logp);
  const double mean = raw.cast<double>().mean();
  const double var = (raw.cast<double>().array() - mean).square().mean();
  EXPECT_NEAR(mean, ws.net.output()(0, 0), 0.02);
  EXPECT_NEAR(std::sqrt(var), std::exp(-0.3), 0.02);
}

TEST(GaussianPolicy, EntropyIsTheClosedForm) {
  const GaussianPolicy<double> pi(kObs, kAct, SmallOptions(kPlain));
  const Vector<double> params = RandomParams(pi, 32);
  auto ws = pi.MakeWorkspace(kBatch);
  pi.Forward(params.data(), RandomObs(33), ws);
  RowVector<double> h(kBatch);
  pi.Entropy(params.data(), ws, h);
  const auto ls = pi.LogStd(params.data());
  EXPECT_NEAR(h(0), ls.sum() + kAct * 0.5 * std::log(2 * M_PI * M_E), 1e-12);
}

TEST(CategoricalPolicy, LogProbEntropyAndKlGradientsMatchFiniteDifferences) {
  const int k = 4;
  const CategoricalPolicy<double> pi(kObs, k, SmallOptions(kPlain));
  const Vector<double> params = RandomParams(pi, 40), old_params = RandomParams(pi, 41);
  const Matrix<double> obs = RandomObs(42);
  auto ws = pi.MakeWorkspace(kBatch);
  Matrix<double> raw(1, kBatch), action(1, kBatch), old_dist(k, kBatch);
  RowVector<double> logp(kBatch), weight(kBatch);
  FillNormal(weight, 43);
  Rng rng(44);
  pi.Forward(old_params.data(), obs, ws);
  pi.DistParams(old_params.data(), ws, old_dist);
  pi.Forward(params.data(), obs, ws);
  pi.Sample(params.data(), ws, rng, raw, action, logp);
  const double entropy_coef = -0.21;
  auto loss = [&](const Vector<double>& p) {
    auto w2 = pi.MakeWorkspace(kBatch);
    RowVector<double> lp(kBatch), h(kBatch);
    pi.Forward(p.data(), obs, w2);
    pi.LogProb(p.data(), w2, raw, lp);
    pi.Entropy(p.data(), w2, h);
    return (weight.array() * lp.array()).sum() + entropy_coef * h.sum();
  };
  Vector<double> grad(pi.num_params());
  pi.BackwardLogProb(params.data(), ws, raw, weight, entropy_coef, grad.data());
  ExpectGradientMatchesFd(loss, params, grad);

  auto kl_sum = [&](const Vector<double>& p) {
    auto w2 = pi.MakeWorkspace(kBatch);
    RowVector<double> kl(kBatch);
    pi.Forward(p.data(), obs, w2);
    pi.Kl(p.data(), w2, old_dist, kl);
    EXPECT_TRUE((kl.array() >= -1e-15).all());
    return 0.5 * kl.sum();
  };
  pi.BackwardKl(params.data(), ws, old_dist, 0.5, grad.data());
  ExpectGradientMatchesFd(kl_sum, params, grad);
}

TEST(CategoricalPolicy, FisherVectorProductMatchesTheKlHessian) {
  const int k = 3;
  const CategoricalPolicy<double> pi(kObs, k, SmallOptions(kPlain));
  const Vector<double> params = RandomParams(pi, 50);
  const Matrix<double> obs = RandomObs(51);
  auto ws = pi.MakeWorkspace(kBatch);
  Matrix<double> self_dist(k, kBatch);
  pi.Forward(params.data(), obs, ws);
  pi.DistParams(params.data(), ws, self_dist);
  auto kl_grad = [&](const Vector<double>& p) {
    auto w2 = pi.MakeWorkspace(kBatch);
    pi.Forward(p.data(), obs, w2);
    Vector<double> g(pi.num_params());
    pi.BackwardKl(p.data(), w2, self_dist, 1.0 / kBatch, g.data());
    return g;
  };
  Vector<double> v(pi.num_params()), fv(pi.num_params());
  FillNormal(v, 52);
  pi.FisherVectorProduct(params.data(), ws, v.data(), fv.data());
  const double h = 1e-5;
  const Vector<double> fd = (kl_grad(params + h * v) - kl_grad(params - h * v)) / (2 * h);
  EXPECT_TRUE(testing::GradientsAgree(fv, fd, 1e-5, 1e-8));
  // F is positive semi-definite.
  EXPECT_GE(v.dot(fv), 0.0);
}

TEST(CategoricalPolicy, SamplingFrequenciesMatchTheSoftmax) {
  const int k = 3, n = 30000;
  const CategoricalPolicy<float> pi(kObs, k, SmallOptions(kPlain));
  Vector<float> params(pi.num_params());
  Rng init(60);
  pi.Init(params, init);
  auto ws = pi.MakeWorkspace(n);
  pi.Forward(params.data(), Matrix<float>::Ones(kObs, n), ws);
  Matrix<float> raw(1, n), action(1, n);
  RowVector<float> logp(n);
  Rng rng(61);
  pi.Sample(params.data(), ws, rng, raw, action, logp);
  for (int a = 0; a < k; ++a) {
    const double freq = (raw.array() == static_cast<float>(a)).cast<double>().mean();
    EXPECT_NEAR(freq, std::exp(ws.dist(a, 0)), 0.01) << "action " << a;
  }
  Matrix<float> mode(1, n);
  pi.Mode(params.data(), ws, mode);
  Eigen::Index best;
  ws.dist.col(0).maxCoeff(&best);
  EXPECT_EQ(mode(0, 0), static_cast<float>(best));
}

}  // namespace
}  // namespace tailsafe::core
