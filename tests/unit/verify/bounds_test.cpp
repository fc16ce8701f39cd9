// Bounds on MLP outputs (verify/bounds.h): the toy network's known bounds (IBP [-6, 4], CROWN
// [-3, 3], alpha-CROWN [-3, 2], true range [-2, 1]), soundness on random networks and boxes
// against 10^5 sampled inputs, CROWN never looser than IBP, alpha-CROWN never looser than CROWN,
// and the alpha gradient against finite differences.
#include "verify/bounds.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"

namespace tailsafe::verify {
namespace {

using core::Activation;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// z1 = W1 x, h = ReLU(z1), z2 = W2 h; x in [-1, 2] x [-2, 1].
Network Toy() {
  Network::Layer a, b;
  a.w.resize(2, 2);
  a.w << 1, -1, 2, -1;
  a.b = VectorXd::Zero(2);
  a.act = Activation::kRelu;
  b.w.resize(1, 2);
  b.w << 1, -1;
  b.b = VectorXd::Zero(1);
  return Network({a, b});
}

Box ToyBox() {
  Box box{VectorXd(2), VectorXd(2)};
  box.lo << -1, -2;
  box.hi << 2, 1;
  return box;
}

TEST(Bounds, TheToyNetworksKnownBounds) {
  const Network net = Toy();
  const Box box = ToyBox();
  const Crown crown(net, box);
  EXPECT_NEAR(crown.pre_activation()[0].lo(0), -2, 1e-8);
  EXPECT_NEAR(crown.pre_activation()[0].hi(0), 4, 1e-8);
  EXPECT_NEAR(crown.pre_activation()[0].lo(1), -3, 1e-8);
  EXPECT_NEAR(crown.pre_activation()[0].hi(1), 6, 1e-8);
  const struct {
    BoundMethod method;
    double lo, hi;
  } expected[] = {
      {BoundMethod::kIbp, -6, 4}, {BoundMethod::kCrown, -3, 3}, {BoundMethod::kAlphaCrown, -3, 2}};
  for (const auto& e : expected) {
    AlphaOptions o;
    o.iterations = 300;
    const Box out = OutputBounds(net, box, e.method, o);
    EXPECT_NEAR(out.lo(0), e.lo, 1e-4) << BoundMethodName(e.method);
    EXPECT_NEAR(out.hi(0), e.hi, 1e-4) << BoundMethodName(e.method);
    EXPECT_LE(out.lo(0), e.lo) << BoundMethodName(e.method);  // widened outwards, never inwards
    EXPECT_GE(out.hi(0), e.hi) << BoundMethodName(e.method);
  }
}

Network RandomNetwork(core::Rng& rng, int in, std::vector<int> widths, Activation hidden,
                      Activation output) {
  std::vector<Network::Layer> layers;
  int prev = in;
  for (std::size_t l = 0; l < widths.size(); ++l) {
    Network::Layer layer;
    layer.w.resize(widths[l], prev);
    layer.b.resize(widths[l]);
    for (Eigen::Index i = 0; i < layer.w.size(); ++i)
      layer.w.data()[i] = rng.Normal() / std::sqrt(prev);
    for (Eigen::Index i = 0; i < layer.b.size(); ++i) layer.b(i) = 0.3 * rng.Normal();
    layer.act = l + 1 == widths.size() ? output : hidden;
    layers.push_back(std::move(layer));
    prev = widths[l];
  }
  return Network(std::move(layers));
}

// 10^5 inputs (the corners among them) never leave any method's bounds; CROWN's box lies inside
// IBP's and alpha-CROWN's inside CROWN's.
TEST(Bounds, SoundOnRandomNetworksAndBoxes) {
  core::Rng rng(7);
  const struct {
    Activation hidden, output;
  } kinds[] = {{Activation::kRelu, Activation::kIdentity},
               {Activation::kTanh, Activation::kIdentity},
               {Activation::kTanh, Activation::kTanh},
               {Activation::kRelu, Activation::kRelu}};
  int trial = 0;
  for (const auto& kind : kinds) {
    for (int rep = 0; rep < 2; ++rep, ++trial) {
      const int in = 3 + rep;
      const Network net = RandomNetwork(rng, in, {16, 16, 2}, kind.hidden, kind.output);
      Box box{VectorXd(in), VectorXd(in)};
      for (int i = 0; i < in; ++i) {
        const double c = rng.Normal(), r = rng.Uniform(0.05, 1.0);
        box.lo(i) = c - r;
        box.hi(i) = c + r;
      }
      const Box ibp = OutputBounds(net, box, BoundMethod::kIbp);
      const Box crown = OutputBounds(net, box, BoundMethod::kCrown);
      const Box alpha = OutputBounds(net, box, BoundMethod::kAlphaCrown);
      for (int k = 0; k < 2; ++k) {
        EXPECT_GE(crown.lo(k), ibp.lo(k)) << trial;
        EXPECT_LE(crown.hi(k), ibp.hi(k)) << trial;
        EXPECT_GE(alpha.lo(k), crown.lo(k)) << trial;
        EXPECT_LE(alpha.hi(k), crown.hi(k)) << trial;
      }
      VectorXd seen_lo = VectorXd::Constant(2, 1e300), seen_hi = VectorXd::Constant(2, -1e300);
      const int samples = trial == 0 ? 100000 : 12500;
      for (int s = 0; s < samples; ++s) {
        VectorXd x(in);
        for (int i = 0; i < in; ++i)
          x(i) = s < (1 << in) ? ((s >> i) & 1 ? box.hi(i) : box.lo(i))
                               : rng.Uniform(box.lo(i), box.hi(i));
        const VectorXd y = net.Forward(x);
        seen_lo = seen_lo.cwiseMin(y);
        seen_hi = seen_hi.cwiseMax(y);
      }
      for (int k = 0; k < 2; ++k) {
        EXPECT_LE(alpha.lo(k), seen_lo(k)) << trial;
        EXPECT_GE(alpha.hi(k), seen_hi(k)) << trial;
      }
      // Not vacuous: on these small boxes CROWN is much tighter than IBP somewhere.
      if (kind.hidden == Activation::kRelu && kind.output == Activation::kIdentity) {
        EXPECT_LT(crown.width().sum(), ibp.width().sum()) << trial;
      }
    }
  }
}

TEST(Bounds, IbpIsSoundInFloatingPointOnCancellingSums) {
  // 1e16 + t - 1e16 = t exactly; to nearest (ulp 2 at 1e16) t = 3.5 comes out 4 and t = 0.5
  // comes out 0. Outward rounding keeps t inside at both ends.
  Network::Layer layer;
  layer.w.resize(1, 3);
  layer.w << 1, 1, -1;
  layer.b = VectorXd::Zero(1);
  const Network net({layer});
  for (double t : {3.5, 0.5}) {
    Box box{VectorXd(3), VectorXd(3)};
    box.lo << 1e16, t, 1e16;
    box.hi = box.lo;
    const Box out = OutputBounds(net, box, BoundMethod::kIbp);
    EXPECT_LE(out.lo(0), t);
    EXPECT_GE(out.hi(0), t);
  }
}

// The gradient of the lower bound in the ReLU lower slopes against central differences, at
// slopes off the kinks of the line choice.
TEST(Bounds, AlphaGradientMatchesFiniteDifferences) {
  core::Rng rng(11);
  const Network net = RandomNetwork(rng, 3, {8, 8, 1}, Activation::kRelu, Activation::kIdentity);
  Box box{VectorXd::Constant(3, -1.0), VectorXd::Constant(3, 1.0)};
  const Crown crown(net, box);
  std::vector<VectorXd> alpha = crown.AdaptiveAlpha(), grad;
  for (VectorXd& a : alpha)
    for (Eigen::Index j = 0; j < a.size(); ++j) a(j) = rng.Uniform(0.2, 0.8);
  const VectorXd c = VectorXd::Constant(1, 1.0);
  crown.LowerBound(c, alpha, &grad);
  int unstable = 0;
  for (std::size_t l = 0; l < alpha.size(); ++l)
    for (Eigen::Index j = 0; j < alpha[l].size(); ++j) {
      const double h = 1e-6;
      std::vector<VectorXd> up = alpha, down = alpha;
      up[l](j) += h;
      down[l](j) -= h;
      const double fd =
          (crown.LowerBound(c, up, nullptr) - crown.LowerBound(c, down, nullptr)) / (2 * h);
      EXPECT_NEAR(grad[l](j), fd, 1e-6 * (1 + std::abs(fd))) << l << " " << j;
      unstable += grad[l](j) != 0;
    }
  EXPECT_GT(unstable, 2);  // the check saw neurons whose slope matters
}

TEST(Bounds, MethodNames) {
  for (BoundMethod m : {BoundMethod::kIbp, BoundMethod::kCrown, BoundMethod::kAlphaCrown})
    EXPECT_EQ(ParseBoundMethod(BoundMethodName(m)).value(), m);
  EXPECT_NE(ParseBoundMethod("dp").status().message().find("unknown bound method 'dp'"),
            std::string::npos);
}

}  // namespace
}  // namespace tailsafe::verify
