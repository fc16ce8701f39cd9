#include "core/optim.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tailsafe::core {
namespace {

TEST(Adam, FollowsTheHandComputedSequence) {
  // lr 0.1, beta1 0.9, beta2 0.999, eps 1e-8; theta0 = (1, -2).
  // Step 1: m_hat = g, v_hat = g^2, so theta moves by lr * sign(g) (up to eps).
  // Step 2, first coordinate: m = 0.9 * 0.01 + 0.1 * 0.2 = 0.029, v = 0.999e-5 + 0.001 * 0.04 =
  // 4.999e-5; m_hat = 0.029 / 0.19, v_hat = 4.999e-5 / 0.001999; step = 0.1 * 0.152632 / 0.158138.
  Adam<double> adam(2, {0.1, 0.9, 0.999, 1e-8});
  Vector<double> theta(2);
  theta << 1.0, -2.0;
  const double grads[3][2] = {{0.1, -0.3}, {0.2, 0.1}, {-0.5, 0.4}};
  const double expected[3][2] = {{0.900000009999999, -1.9000000033333333},
                                 {0.803481813521253, -1.8599781479280808},
                                 {0.8313593786730924, -1.8909340229694034}};
  for (int t = 0; t < 3; ++t) {
    Vector<double> g(2);
    g << grads[t][0], grads[t][1];
    adam.Step(theta, g);
    EXPECT_NEAR(theta(0), expected[t][0], 1e-12) << "step " << t + 1;
    EXPECT_NEAR(theta(1), expected[t][1], 1e-12) << "step " << t + 1;
  }
  EXPECT_EQ(adam.steps(), 3);
}

TEST(Adam, FloatMatchesDouble) {
  Adam<float> af(3, {});
  Adam<double> ad(3, {});
  Vector<float> pf = Vector<float>::Ones(3);
  Vector<double> pd = Vector<double>::Ones(3);
  for (int t = 0; t < 50; ++t) {
    Vector<double> g(3);
    g << std::sin(t), std::cos(0.5 * t), 0.01 * t;
    af.Step(pf, g.cast<float>());
    ad.Step(pd, g);
  }
  EXPECT_LT((pf.cast<double>() - pd).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(Adam, MinimisesAQuadratic) {
  Adam<double> adam(2, {0.05});
  Vector<double> x(2);
  x << 3, -4;
  for (int t = 0; t < 2000; ++t) adam.Step(x, 2 * x);
  EXPECT_LT(x.norm(), 1e-3);
}

TEST(Sgd, MomentumMatchesTheRecurrence) {
  Sgd<double> sgd(1, {0.1, 0.5});
  Vector<double> x = Vector<double>::Constant(1, 1.0);
  // u1 = 1, x = 0.9; u2 = 0.5 + 1 = 1.5, x = 0.75
  sgd.Step(x, Vector<double>::Constant(1, 1.0));
  EXPECT_DOUBLE_EQ(x(0), 0.9);
  sgd.Step(x, Vector<double>::Constant(1, 1.0));
  EXPECT_DOUBLE_EQ(x(0), 0.75);
}

TEST(ClipGradNorm, ScalesOnlyWhenAboveTheLimit) {
  Vector<double> g(2);
  g << 3, 4;
  EXPECT_DOUBLE_EQ(ClipGradNorm<double>(g, 10.0), 5.0);
  EXPECT_DOUBLE_EQ(g(0), 3.0);
  EXPECT_DOUBLE_EQ(ClipGradNorm<double>(g, 1.0), 5.0);
  EXPECT_NEAR(g.norm(), 1.0, 1e-15);
  EXPECT_NEAR(g(0) / g(1), 0.75, 1e-15);
}

TEST(AdamOptions, ValidateNamesTheField) {
  AdamOptions o;
  o.beta2 = 1.0;
  EXPECT_NE(o.Validate().message().find("beta2"), std::string::npos);
  o = {};
  o.lr = -1;
  EXPECT_NE(o.Validate().message().find("lr"), std::string::npos);
}

}  // namespace
}  // namespace tailsafe::core
