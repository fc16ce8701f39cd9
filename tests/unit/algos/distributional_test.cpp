// dppo-lag's risk advantages: known answers, and the likelihood-ratio gradient they imply equals
// a finite-difference gradient of the risk of a two-armed mixture; the chance-constraint report.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "algos/distributional.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::RowVector;

risk::RiskMeasure Cvar(double alpha, risk::Tail tail) { return risk::RiskMeasure({risk::RiskKind::kCvar, tail, alpha}); }

TEST(RiskAdvantage, ExpectationGivesTheOrdinaryAdvantage) {
  const risk::RiskMeasure mean({risk::RiskKind::kExpectation, risk::Tail::kLower, 1.0});
  const RiskAdvantage adv(mean, 4);
  EXPECT_TRUE(adv.is_mean());
  Matrix<float> atoms(4, 2);
  atoms << 0, -2, 1, 0, 2, 1, 5, 9;
  RowVector<float> g(2), out(2);
  g << 1.5f, 3.0f;
  adv.Apply(atoms, g, out);
  EXPECT_NEAR(out(0), 1.5 - 2.0, 1e-6);
  EXPECT_NEAR(out(1), 3.0 - 2.0, 1e-6);
}

TEST(RiskAdvantage, LowerCvarKnownAnswer) {
  // Atoms 0, 1, 2, 3 at fractions 1/8, 3/8, 5/8, 7/8; CVaR_0.5 lower: g(u) = min(2u, 1), slopes
  // below / between / above the atoms: 2, 2, 1, 0, 0. psi(1.5) = 2 * 1 + 1 * 0.5 = 2.5; the
  // baseline is mean(psi(q)) = mean(0, 2, 3, 3) = 2.
  const risk::RiskMeasure rho = Cvar(0.5, risk::Tail::kLower);
  const RiskAdvantage adv(rho, 4);
  Matrix<float> atoms(4, 1);
  atoms << 0, 1, 2, 3;
  EXPECT_NEAR(adv.Psi(atoms.data(), 1.5), 2.5, 1e-12);
  EXPECT_NEAR(adv.Psi(atoms.data(), -1.0), -2.0, 1e-12);  // slope 2 below the first atom
  EXPECT_NEAR(adv.Psi(atoms.data(), 10.0), 3.0, 1e-12);   // flat above the tail
  RowVector<float> g(1), out(1);
  g << 1.5f;
  adv.Apply(atoms, g, out);
  EXPECT_NEAR(out(0), 0.5, 1e-6);
}

TEST(RiskAdvantage, UpperCvarPenalisesOnlyTheUpperTail) {
  const risk::RiskMeasure rho = Cvar(0.25, risk::Tail::kUpper);
  const RiskAdvantage adv(rho, 8);
  Matrix<float> atoms(8, 1);
  atoms << 0, 1, 2, 3, 4, 5, 6, 7;
  // Below the tail psi is constant; in it, it grows with slope 1 / alpha = 4.
  EXPECT_NEAR(adv.Psi(atoms.data(), 1.0), adv.Psi(atoms.data(), 3.0), 1e-12);
  EXPECT_NEAR(adv.Psi(atoms.data(), 9.0) - adv.Psi(atoms.data(), 8.0), 4.0, 1e-12);
}

// Quantile function of the mixture (1 - p) U(a0, b0) + p U(a1, b1), by bisection on the CDF.
struct Mixture {
  double p, a0 = 0, b0 = 1, a1 = -1, b1 = 3;
  double Cdf(double x) const {
    auto u = [](double x, double a, double b) { return std::clamp((x - a) / (b - a), 0.0, 1.0); };
    return (1 - p) * u(x, a0, b0) + p * u(x, a1, b1);
  }
  double Quantile(double t) const {
    double lo = -1, hi = 3;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      (Cdf(mid) < t ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
  // rho_g = int_0^1 F^-1(u) g'(u) du = sum over fine cells of F^-1(mid) (g(u_hi) - g(u_lo)).
  double Risk(const risk::RiskMeasure& rho) const {
    const int m = 20000;
    double r = 0;
    for (int i = 0; i < m; ++i)
      r += Quantile((i + 0.5) / m) * (rho.Distortion((i + 1.0) / m) - rho.Distortion(static_cast<double>(i) / m));
    return r;
  }
};

void ExpectLikelihoodRatioGradientMatchesFd(const risk::RiskMeasure& rho) {
  // Policy p = sigmoid(theta) on arm 1. d rho / d theta by central differences against
  // sum_a dp_a/dtheta E_a[psi(X)] (the LR gradient with the psi advantage), psi from N ideal atoms.
  const double theta = -0.3, h = 1e-4;
  auto sigmoid = [](double t) { return 1 / (1 + std::exp(-t)); };
  const double fd = (Mixture{sigmoid(theta + h)}.Risk(rho) - Mixture{sigmoid(theta - h)}.Risk(rho)) / (2 * h);
  const Mixture mix{sigmoid(theta)};
  const int n = 400;
  std::vector<float> atoms(n);
  for (int i = 0; i < n; ++i) atoms[i] = static_cast<float>(mix.Quantile((i + 0.5) / n));
  const RiskAdvantage adv(rho, n);
  auto mean_psi = [&](double a, double b) {
    const int m = 4000;
    double s = 0;
    for (int i = 0; i < m; ++i) s += adv.Psi(atoms.data(), a + (b - a) * (i + 0.5) / m) / m;
    return s;
  };
  const double dp = mix.p * (1 - mix.p);
  const double lr = dp * (mean_psi(mix.a1, mix.b1) - mean_psi(mix.a0, mix.b0));
  EXPECT_NEAR(lr, fd, 0.01 * std::abs(fd) + 1e-3) << risk::RiskKindName(rho.options().kind);
}

TEST(RiskAdvantage, LikelihoodRatioGradientMatchesFiniteDifferences) {
  ExpectLikelihoodRatioGradientMatchesFd(Cvar(0.2, risk::Tail::kLower));
  ExpectLikelihoodRatioGradientMatchesFd(Cvar(0.3, risk::Tail::kUpper));
  ExpectLikelihoodRatioGradientMatchesFd(risk::RiskMeasure({risk::RiskKind::kExpectation, risk::Tail::kLower, 1.0}));
  risk::RiskOptions wang{risk::RiskKind::kWang, risk::Tail::kLower, 1.0};
  wang.eta = -0.75;
  ExpectLikelihoodRatioGradientMatchesFd(risk::RiskMeasure(wang));
}

// Episode reference: a two-step episode whose cost is C = c0 + X, c0 in {0, 2} with equal
// probability (not the policy's doing) and X from the arm the policy draws at step 2 (arm 1 with
// p = sigmoid(theta): U(-1, 3), arm 0: U(0, 1)). The static risk of C has the gradient
// E[psi_C(c0 + X) d log p(arm) / d theta] with psi_C from the law of C; ApplyEpisode gives it
// from the sorted samples of C (the window) with prefix c0, whatever the per-state atoms (a
// baseline). Checked against central differences of rho(C).
TEST(RiskAdvantage, EpisodeReferenceGivesTheStaticRiskGradient) {
  struct Uniform { double w, a, b; };
  auto law = [](double p) {
    std::vector<Uniform> u;
    for (double c0 : {0.0, 2.0}) {
      u.push_back({0.5 * (1 - p), c0 + 0.0, c0 + 1.0});
      u.push_back({0.5 * p, c0 - 1.0, c0 + 3.0});
    }
    return u;
  };
  auto quantile = [](const std::vector<Uniform>& u, double t) {
    double lo = -1, hi = 5;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      double f = 0;
      for (const Uniform& c : u) f += c.w * std::clamp((mid - c.a) / (c.b - c.a), 0.0, 1.0);
      (f < t ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  };
  const risk::RiskMeasure rho = Cvar(0.2, risk::Tail::kUpper);
  auto risk_of = [&](double p) {
    const auto u = law(p);
    const int m = 20000;
    double r = 0;
    for (int i = 0; i < m; ++i)
      r += quantile(u, (i + 0.5) / m) * (rho.Distortion((i + 1.0) / m) - rho.Distortion(static_cast<double>(i) / m));
    return r;
  };
  auto sigmoid = [](double t) { return 1 / (1 + std::exp(-t)); };
  const double theta = -0.3, h = 1e-4, p = sigmoid(theta);
  const double fd = (risk_of(sigmoid(theta + h)) - risk_of(sigmoid(theta - h))) / (2 * h);
  // The window: 400 sorted quantiles of C.
  const int w = 400;
  std::vector<float> ref(w);
  for (int i = 0; i < w; ++i) ref[i] = static_cast<float>(quantile(law(p), (i + 0.5) / w));
  const RiskAdvantage adv(rho, w);
  // Columns: c0 x arm x 2000 evenly spaced X; per-state atoms: an arbitrary baseline law.
  const int m = 2000, n_atoms = 5;
  Matrix<float> atoms(n_atoms, m);
  for (int j = 0; j < n_atoms; ++j) atoms.row(j).setConstant(0.5f * j);
  RowVector<float> prefix(m), g(m), out(m);
  auto lr_gradient = [&] {
    double lr = 0;
    for (double c0 : {0.0, 2.0}) {
      for (int arm = 0; arm < 2; ++arm) {
        const double a = arm ? -1.0 : 0.0, b = arm ? 3.0 : 1.0;
        for (int i = 0; i < m; ++i) g(i) = static_cast<float>(a + (b - a) * (i + 0.5) / m);
        prefix.setConstant(static_cast<float>(c0));
        adv.ApplyEpisode(ref.data(), atoms, prefix, g, out);
        const double prob = arm ? p : 1 - p, dlogp = arm ? 1 - p : -p;
        lr += 0.5 * prob * dlogp * out.mean();
      }
    }
    return lr;
  };
  const double lr = lr_gradient();
  EXPECT_NEAR(lr, fd, 0.02 * std::abs(fd) + 1e-3);
  // The per-state atoms are a baseline: shifting them changes no expectation.
  atoms.array() += 7.0f;
  EXPECT_NEAR(lr_gradient(), lr, 1e-4);
}

TEST(ChanceConstraint, PooledAtomsGiveTheMixtureTail) {
  // Two initial states with atoms {0, 10} and {20, 30}: pooled law uniform on {0, 10, 20, 30}.
  const auto r = CompareCostTail({{0, 10}, {20, 30}}, {5, 25}, 0.5, 15);
  ASSERT_TRUE(r.ok());
  EXPECT_DOUBLE_EQ(r.value().predicted_exceed, 0.5);
  EXPECT_DOUBLE_EQ(r.value().predicted_cvar, 25.0);
  EXPECT_DOUBLE_EQ(r.value().predicted_mean, 15.0);
  EXPECT_DOUBLE_EQ(r.value().mc_exceed, 0.5);
  EXPECT_DOUBLE_EQ(r.value().mc_cvar, 25.0);
  EXPECT_FALSE(CompareCostTail({{0}}, {1, 2}, 0.1, 1).ok());
}

}  // namespace
}  // namespace tailsafe::algos
