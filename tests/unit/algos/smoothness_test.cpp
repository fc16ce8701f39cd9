// SA-PPO's smoothness regulariser (algos/smoothness.h): finite-difference checks of its input
// and parameter gradients for Gaussian and categorical policies, and the closed-form inner max
// of a linear Gaussian policy.
#include "algos/smoothness.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/testing/gradient_check.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::Vector;

struct Fixture {
  std::unique_ptr<core::Policy<float>> pi;
  Vector<float> params;
  Matrix<float> x, delta;
};

Fixture Make(bool discrete, std::vector<int> hidden, std::uint64_t seed) {
  core::PolicyOptions o;
  o.hidden = std::move(hidden);
  Fixture f;
  if (discrete)
    f.pi = std::make_unique<core::CategoricalPolicy<float>>(4, 3, o);
  else
    f.pi = std::make_unique<core::GaussianPolicy<float>>(4, 2, o);
  f.params = Vector<float>::Zero(f.pi->num_params());
  core::Rng rng(seed);
  for (Eigen::Index i = 0; i < f.params.size(); ++i)
    f.params(i) = static_cast<float>(0.5 * rng.Normal());
  f.x = Matrix<float>::Zero(4, 5);
  f.delta = Matrix<float>::Zero(4, 5);
  for (Eigen::Index i = 0; i < f.x.size(); ++i) {
    f.x.data()[i] = static_cast<float>(rng.Normal());
    f.delta.data()[i] = static_cast<float>(rng.Uniform(-0.3, 0.3));
  }
  return f;
}

void ExpectGradients(bool discrete) {
  Fixture f = Make(discrete, {8, 8}, discrete ? 2 : 1);
  SmoothnessRegularizer reg(*f.pi, 5);
  reg.SetClean(f.params.data(), f.x);
  // Input gradient of mean_i KL_i (per column: d KL_i / d delta_i, so the mean's is / B).
  const double kl = reg.Kl(f.params.data(), f.x, f.delta, true);
  EXPECT_GT(kl, 0);
  const Matrix<float> g_in = reg.input_gradient();
  const auto in_value = [&](const Vector<double>& d) {
    Matrix<float> m = Eigen::Map<const Matrix<double>>(d.data(), 4, 5).cast<float>();
    return reg.Kl(f.params.data(), f.x, m, false) * 5;  // sum_i KL_i
  };
  const Vector<double> d0 = Eigen::Map<const Vector<float>>(f.delta.data(), 20).cast<double>();
  const Vector<double> fd_in = testing::FiniteDifferenceGradient(in_value, d0, 1e-2);
  EXPECT_TRUE(testing::GradientsAgree(
      Eigen::Map<const Vector<float>>(g_in.data(), 20).cast<double>(), fd_in, 3e-3, 2e-4));
  // Parameter gradient with the clean outputs held fixed: coef / B d(sum_i KL_i)/dparams.
  reg.Kl(f.params.data(), f.x, f.delta, false);
  Vector<float> grad = Vector<float>::Zero(f.params.size());
  reg.BackwardParams(f.params.data(), 2.0f, grad.data());
  const int net_params = f.pi->net().num_params();  // the detached log std gets no gradient
  const auto p_value = [&](const Vector<double>& p) {
    Vector<float> q = f.params;
    q.head(net_params) = p.cast<float>();
    return 2.0 * reg.Kl(q.data(), f.x, f.delta, false);
  };
  const Vector<double> fd_p =
      testing::FiniteDifferenceGradient(p_value, f.params.head(net_params).cast<double>(), 1e-2);
  EXPECT_TRUE(testing::GradientsAgree(grad.head(net_params).cast<double>(), fd_p, 3e-3, 2e-4));
  if (!discrete) EXPECT_EQ(grad.tail(f.pi->num_params() - net_params).cwiseAbs().maxCoeff(), 0);
}

TEST(Smoothness, GaussianGradientsMatchFiniteDifferences) { ExpectGradients(false); }
TEST(Smoothness, CategoricalGradientsMatchFiniteDifferences) { ExpectGradients(true); }

TEST(Smoothness, InnerMaxOfALinearGaussianPolicyIsTheClosedForm) {
  // mu = W x + b (no hidden layer): KL(delta) = sum_j (W_j . delta)^2 / (2 sigma_j^2), convex,
  // so its max over the box is at a vertex; with one action it is (sum_j r_j |W_1j|)^2 / 2 sigma^2.
  core::PolicyOptions o;
  o.hidden = {};
  o.init_log_std = std::log(0.5);
  core::GaussianPolicy<float> pi(3, 1, o);
  Vector<float> params(pi.num_params());
  params << 0.7f, -1.3f, 0.4f, 0.2f, static_cast<float>(std::log(0.5));  // W, b, log sigma
  Vector<float> radius(3);
  radius << 0.1f, 0.2f, 0.05f;
  Matrix<float> x(3, 4);
  x.setRandom();
  const double optimum = std::pow(0.1 * 0.7 + 0.2 * 1.3 + 0.05 * 0.4, 2) / (2 * 0.25);
  SmoothnessRegularizer reg(pi, 4);
  core::Rng rng(7);
  Vector<float> grad = Vector<float>::Zero(pi.num_params());
  const double kl = reg.AddGradient(params.data(), x, radius, 1.0f, 10, rng, grad.data());
  EXPECT_NEAR(kl, optimum, 1e-4 * optimum);
  EXPECT_GT(grad.head(4).cwiseAbs().maxCoeff(), 0);
  EXPECT_EQ(grad(4), 0);  // the detached log std
}

}  // namespace
}  // namespace tailsafe::algos
