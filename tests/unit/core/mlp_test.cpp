#include "core/mlp.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/testing/gradient_check.h"

namespace tailsafe::core {
namespace {

using testing::ExpectGradientMatchesFd;
using testing::FillNormal;

// loss(params, x) = sum(w .* mlp(x)) for a fixed random w.
struct Probe {
  Mlp<double> mlp;
  Matrix<double> x, w;
  Vector<double> params;

  Probe(const MlpSpec& spec, int batch, std::uint64_t seed)
      : mlp(spec), x(spec.input_dim, batch), w(spec.output_dim, batch), params(mlp.num_params()) {
    Rng rng(seed);
    mlp.Init(params, rng, {InitScheme::kGlorotUniform, 1.0, 1.0});
    // Non-zero biases so that their gradients are exercised.
    for (int l = 0; l < mlp.num_layers(); ++l)
      for (int i = 0; i < mlp.layer(l).out; ++i) mlp.Bias(params.data(), l)(i) = rng.Normal(0, 0.3);
    FillNormal(x, seed + 1);
    FillNormal(w, seed + 2);
  }
  double Loss(const Vector<double>& p, const Matrix<double>& input) const {
    auto ws = mlp.MakeWorkspace(static_cast<int>(input.cols()));
    mlp.Forward(p.data(), input, ws);
    return (ws.output().array() * w.array()).sum();
  }
};

class MlpLayerGradient : public ::testing::TestWithParam<Activation> {};

TEST_P(MlpLayerGradient, MatchesFiniteDifferencesForParamsAndInput) {
  // A single layer with the activation under test as its output activation.
  Probe probe(MlpSpec{3, {}, 4, Activation::kIdentity, GetParam()}, 5, 11);
  auto ws = probe.mlp.MakeWorkspace(5);
  probe.mlp.Forward(probe.params.data(), probe.x, ws);
  Vector<double> grad(probe.mlp.num_params());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, grad.data(), false, true);
  ExpectGradientMatchesFd([&](const Vector<double>& p) { return probe.Loss(p, probe.x); },
                          probe.params, grad);
  const Matrix<double> d_input = ws.d_input.leftCols(5);
  const Vector<double> x_flat = probe.x.reshaped();
  ExpectGradientMatchesFd(
      [&](const Vector<double>& x) { return probe.Loss(probe.params, x.reshaped(3, 5)); }, x_flat,
      d_input.reshaped());
}

INSTANTIATE_TEST_SUITE_P(Activations, MlpLayerGradient,
                         ::testing::Values(Activation::kTanh, Activation::kRelu,
                                           Activation::kIdentity));

TEST(Mlp, WholeNetworkGradientMatchesFiniteDifferences) {
  Probe probe(MlpSpec{4, {7, 6}, 3, Activation::kTanh, Activation::kTanh}, 9, 21);
  auto ws = probe.mlp.MakeWorkspace(16);  // max_batch larger than the batch
  probe.mlp.Forward(probe.params.data(), probe.x, ws);
  Vector<double> grad(probe.mlp.num_params());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, grad.data(), false, true);
  ExpectGradientMatchesFd([&](const Vector<double>& p) { return probe.Loss(p, probe.x); },
                          probe.params, grad);
  const Matrix<double> d_input = ws.d_input.leftCols(9);
  ExpectGradientMatchesFd(
      [&](const Vector<double>& x) { return probe.Loss(probe.params, x.reshaped(4, 9)); },
      probe.x.reshaped(), d_input.reshaped());
}

TEST(Mlp, ReluNetworkGradientMatchesFiniteDifferences) {
  Probe probe(MlpSpec{3, {8, 8}, 2, Activation::kRelu, Activation::kIdentity}, 6, 31);
  auto ws = probe.mlp.MakeWorkspace(6);
  probe.mlp.Forward(probe.params.data(), probe.x, ws);
  Vector<double> grad(probe.mlp.num_params());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, grad.data());
  ExpectGradientMatchesFd([&](const Vector<double>& p) { return probe.Loss(p, probe.x); },
                          probe.params, grad);
}

TEST(Mlp, AccumulateAddsToTheExistingGradient) {
  Probe probe(MlpSpec{3, {5}, 2}, 4, 41);
  auto ws = probe.mlp.MakeWorkspace(4);
  probe.mlp.Forward(probe.params.data(), probe.x, ws);
  Vector<double> once(probe.mlp.num_params()), twice(probe.mlp.num_params());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, once.data());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, twice.data());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, twice.data(), /*accumulate=*/true);
  EXPECT_TRUE(twice.isApprox(2 * once, 1e-14));
}

TEST(Mlp, InputGradientAloneEqualsTheOneOfTheFullBackwardPass) {
  // grad = nullptr skips the parameter gradients (a critic differentiated in its action input).
  Probe probe(MlpSpec{4, {7, 6}, 3, Activation::kRelu, Activation::kIdentity}, 300, 51);
  auto ws = probe.mlp.MakeWorkspace(300);  // more than one 256-column chunk
  probe.mlp.Forward(probe.params.data(), probe.x, ws);
  Vector<double> grad(probe.mlp.num_params());
  probe.mlp.Backward(probe.params.data(), probe.w, ws, grad.data(), false, true);
  const Matrix<double> full = ws.d_input.leftCols(300);
  ws.d_input.setZero();
  probe.mlp.Backward(probe.params.data(), probe.w, ws, nullptr, false, true);
  EXPECT_EQ(ws.d_input.leftCols(300), full);
}

TEST(Mlp, JvpMatchesDirectionalFiniteDifference) {
  Probe probe(MlpSpec{4, {6, 5}, 3}, 7, 51);
  auto ws = probe.mlp.MakeWorkspace(7), tangent = probe.mlp.MakeWorkspace(7);
  Vector<double> v(probe.mlp.num_params());
  FillNormal(v, 52);
  probe.mlp.Forward(probe.params.data(), probe.x, ws);
  probe.mlp.Jvp(probe.params.data(), v.data(), ws, tangent);
  const Matrix<double> jv = tangent.act.back().leftCols(7);
  const double h = 1e-6;
  auto out_at = [&](const Vector<double>& p) {
    auto w2 = probe.mlp.MakeWorkspace(7);
    probe.mlp.Forward(p.data(), probe.x, w2);
    return Matrix<double>(w2.output());
  };
  const Vector<double> plus = probe.params + h * v, minus = probe.params - h * v;
  const Matrix<double> fd = (out_at(plus) - out_at(minus)) / (2 * h);
  EXPECT_LT((jv - fd).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_GT(jv.cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Mlp, FloatAndDoubleAgreeFromTheSameSeed) {
  const MlpSpec spec{4, {64, 64}, 2};
  const Mlp<float> mf(spec);
  const Mlp<double> md(spec);
  Vector<float> pf(mf.num_params());
  Vector<double> pd(md.num_params());
  Rng r1(7), r2(7);
  mf.Init(pf, r1, {});
  md.Init(pd, r2, {});
  EXPECT_LT((pf.cast<double>() - pd).cwiseAbs().maxCoeff(), 1e-6);
  Matrix<double> x(4, 32);
  FillNormal(x, 8);
  auto wf = mf.MakeWorkspace(32);
  auto wd = md.MakeWorkspace(32);
  mf.Forward(pf.data(), x.cast<float>(), wf);
  md.Forward(pd.data(), x, wd);
  EXPECT_LT((wf.output().cast<double>() - wd.output()).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(Mlp, OrthogonalInitHasOrthonormalRowsOrColumnsScaledByTheGain) {
  const Mlp<double> mlp(MlpSpec{4, {64, 64}, 1});
  Vector<double> p(mlp.num_params());
  Rng rng(3);
  mlp.Init(p, rng, {InitScheme::kOrthogonal, 2.0, 0.5});
  // 64 x 4: orthonormal columns times 2; 64 x 64: orthogonal times 2; 1 x 64: unit row times 0.5.
  const Matrix<double> w0 = mlp.Weight(p.data(), 0), w1 = mlp.Weight(p.data(), 1),
                       w2 = mlp.Weight(p.data(), 2);
  EXPECT_TRUE((w0.transpose() * w0).isApprox(4.0 * Matrix<double>::Identity(4, 4), 1e-12));
  EXPECT_TRUE((w1 * w1.transpose()).isApprox(4.0 * Matrix<double>::Identity(64, 64), 1e-12));
  EXPECT_NEAR(w2.norm(), 0.5, 1e-12);
  EXPECT_EQ(mlp.Bias(p.data(), 1).cwiseAbs().sum(), 0.0);
}

// PyTorch's nn.Linear default: weights and biases U(-1/sqrt(fan_in), 1/sqrt(fan_in)), whatever
// the gains. Checked by the bound, the moments of the uniform (mean 0, variance bound^2 / 3) and
// the biases being drawn too.
TEST(Mlp, UniformFanInInitDrawsWeightsAndBiasesWithinOneOverRootFanIn) {
  const Mlp<double> mlp(MlpSpec{16, {256, 64}, 3});
  Vector<double> p(mlp.num_params());
  Rng rng(5);
  mlp.Init(p, rng, {InitScheme::kUniformFanIn, 7.0, 0.01});
  for (int l = 0; l < mlp.num_layers(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(mlp.layer(l).in));
    const Matrix<double> w = mlp.Weight(p.data(), l);
    const Vector<double> b = mlp.Bias(p.data(), l);
    EXPECT_LE(w.cwiseAbs().maxCoeff(), bound) << l;
    EXPECT_GT(w.cwiseAbs().maxCoeff(), 0.95 * bound) << l;  // the gains do not shrink it
    EXPECT_LE(b.cwiseAbs().maxCoeff(), bound) << l;
    EXPECT_GT(b.cwiseAbs().maxCoeff(), 0.0) << l;
    const double n = static_cast<double>(w.size());
    const double var = w.array().square().mean() - std::pow(w.mean(), 2);
    // Standard errors: mean sqrt(1/3 / n) bound, variance about sqrt(4/45 / n) bound^2.
    EXPECT_NEAR(w.mean(), 0.0, 4 * bound * std::sqrt(1.0 / (3 * n))) << l;
    EXPECT_NEAR(var, bound * bound / 3, 4 * bound * bound * std::sqrt(4.0 / (45 * n))) << l;
  }
}

TEST(Mlp, ParameterLayoutIsContiguousPerLayer) {
  const Mlp<float> mlp(MlpSpec{3, {5}, 2});
  EXPECT_EQ(mlp.num_params(), 3 * 5 + 5 + 5 * 2 + 2);
  EXPECT_EQ(mlp.layer(0).w_offset, 0);
  EXPECT_EQ(mlp.layer(0).b_offset, 15);
  EXPECT_EQ(mlp.layer(1).w_offset, 20);
  EXPECT_EQ(mlp.layer(1).b_offset, 30);
}

TEST(Mlp, ForwardAndBackwardDoNotAllocate) {
  const Mlp<float> mlp(MlpSpec{4, {64, 64}, 1});
  Vector<float> p(mlp.num_params()), g(mlp.num_params());
  Rng rng(1);
  mlp.Init(p, rng, {});
  for (int batch : {1, 64, 4096}) {
    auto ws = mlp.MakeWorkspace(4096);
    auto tangent = mlp.MakeWorkspace(4096);
    Matrix<float> x = Matrix<float>::Ones(4, batch), dy = Matrix<float>::Ones(1, batch);
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(false);
#endif
    mlp.Forward(p.data(), x, ws);
    mlp.Backward(p.data(), dy, ws, g.data(), false, true);
    mlp.Jvp(p.data(), g.data(), ws, tangent);
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(true);
#endif
    EXPECT_TRUE(g.allFinite());
  }
}

TEST(MlpSpec, ValidateNamesTheBadField) {
  MlpSpec spec{0, {64}, 1};
  EXPECT_NE(spec.Validate().message().find("input_dim"), std::string::npos);
  spec = {3, {64, -1}, 1};
  EXPECT_NE(spec.Validate().message().find("hidden"), std::string::npos);
  EXPECT_FALSE(ParseActivation("sigmoid").ok());
  EXPECT_EQ(ParseActivation("relu").value(), Activation::kRelu);
}

}  // namespace
}  // namespace tailsafe::core
