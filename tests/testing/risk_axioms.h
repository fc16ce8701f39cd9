// Reusable axiom checks for risk measures: one line per measure in a test,
//   ExpectRiskAxioms(measure, {.coherent = true});
// On random joint samples (X_k, Y_k), k = 1..n (empirical laws, so sums are well defined):
// monotonicity (X <= Y pointwise => rho(X) <= rho(Y)), translation equivariance
// (rho(X + c) = rho(X) + c), positive homogeneity (rho(l X) = l rho(X), l > 0) and, for
// coherent measures, subadditivity for the upper tail (costs: rho(X + Y) <= rho(X) + rho(Y)) or
// superadditivity for the lower tail (returns: rho(X + Y) >= rho(X) + rho(Y)).
#ifndef TAILSAFE_TESTS_TESTING_RISK_AXIOMS_H_
#define TAILSAFE_TESTS_TESTING_RISK_AXIOMS_H_

#include <gtest/gtest.h>

#include "core/rng.h"
#include "risk/risk_measure.h"

namespace tailsafe::testing {

struct Axioms {
  bool homogeneous = true;  // false for the entropic measure
  bool coherent = false;  // sub/superadditive (CVaR, expectation, worst case, concave distortions)
};

inline double Rho(const risk::RiskMeasure& m, const core::Vector<double>& x) {
  core::Vector<double> g(x.size());
  const auto r = m.OfSamples(x, g);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? r.value() : 0.0;
}

inline void ExpectRiskAxioms(const risk::RiskMeasure& m, Axioms axioms, int trials = 200,
                             std::uint64_t seed = 1) {
  core::Rng rng(seed);
  const bool upper = m.options().tail == risk::Tail::kUpper;
  for (int t = 0; t < trials; ++t) {
    const int n = 5 + static_cast<int>(rng.UniformInt(60));
    core::Vector<double> x(n), y(n), d(n);
    // Heavy-ish, skewed samples: exponentials mixed with normals.
    for (int k = 0; k < n; ++k) {
      x(k) = rng.Normal() + (rng.Uniform() < 0.2 ? -std::log(rng.Uniform() + 1e-12) * 3 : 0.0);
      y(k) = rng.Normal(0.5, 2.0);
      d(k) = std::abs(rng.Normal());
    }
    const double rx = Rho(m, x), ry = Rho(m, y);
    const double tol = 1e-9 * (1 + std::abs(rx) + std::abs(ry));
    EXPECT_LE(rx, Rho(m, x + d) + tol) << "monotonicity, trial " << t;
    const double c = rng.Normal(0, 5);
    EXPECT_NEAR(Rho(m, (x.array() + c).matrix()), rx + c, 1e-9 * (1 + std::abs(rx) + std::abs(c)))
        << "translation equivariance, trial " << t;
    if (axioms.homogeneous) {
      const double l = rng.Uniform(0.1, 5);
      EXPECT_NEAR(Rho(m, l * x), l * rx, 1e-9 * (1 + l * std::abs(rx)))
          << "homogeneity, trial " << t;
    }
    if (axioms.coherent) {
      const double sum = Rho(m, x + y);
      if (upper) {
        EXPECT_LE(sum, rx + ry + tol) << "subadditivity, trial " << t;
      } else {
        EXPECT_GE(sum, rx + ry - tol) << "superadditivity (lower tail), trial " << t;
      }
    }
  }
}

}  // namespace tailsafe::testing

#endif  // TAILSAFE_TESTS_TESTING_RISK_AXIOMS_H_
