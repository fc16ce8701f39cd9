// Reusable finite-difference gradient checks (double precision).
//
// ExpectGradientMatchesFd(f, x, analytic): central differences of the scalar function f at x,
// compared entry by entry with the analytic gradient (|a - n| <= atol + rtol |n|). It also
// asserts that the analytic and numeric vectors are not bit-identical: a "gradient" that was
// itself computed by finite differences, or a test that compares a vector with itself, fails.
#ifndef TAILSAFE_TESTS_TESTING_GRADIENT_CHECK_H_
#define TAILSAFE_TESTS_TESTING_GRADIENT_CHECK_H_

#include <gtest/gtest.h>

#include <functional>

#include "core/rng.h"
#include "core/types.h"

namespace tailsafe::testing {

inline core::Vector<double> FiniteDifferenceGradient(
    const std::function<double(const core::Vector<double>&)>& f, core::Vector<double> x,
    double h = 1e-6) {
  core::Vector<double> g(x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double xi = x(i);
    x(i) = xi + h;
    const double fp = f(x);
    x(i) = xi - h;
    const double fm = f(x);
    x(i) = xi;
    g(i) = (fp - fm) / (2 * h);
  }
  return g;
}

inline ::testing::AssertionResult GradientsAgree(const core::Vector<double>& analytic,
                                                 const core::Vector<double>& numeric, double rtol,
                                                 double atol) {
  if (analytic.size() != numeric.size())
    return ::testing::AssertionFailure()
           << "sizes differ: " << analytic.size() << " vs " << numeric.size();
  if (analytic.size() == 0) return ::testing::AssertionFailure() << "empty gradient";
  for (Eigen::Index i = 0; i < analytic.size(); ++i) {
    if (!(std::abs(analytic(i) - numeric(i)) <= atol + rtol * std::abs(numeric(i))))
      return ::testing::AssertionFailure() << "entry " << i << ": analytic " << analytic(i)
                                           << " vs finite difference " << numeric(i);
  }
  if (analytic == numeric)
    return ::testing::AssertionFailure() << "analytic and finite-difference gradients are "
                                            "bit-identical (not an independent check)";
  if (numeric.cwiseAbs().maxCoeff() == 0)
    return ::testing::AssertionFailure() << "the gradient is identically zero: nothing checked";
  return ::testing::AssertionSuccess();
}

inline void ExpectGradientMatchesFd(const std::function<double(const core::Vector<double>&)>& f,
                                    const core::Vector<double>& x,
                                    const core::Vector<double>& analytic, double rtol = 1e-5,
                                    double atol = 1e-7, double h = 1e-6) {
  EXPECT_TRUE(GradientsAgree(analytic, FiniteDifferenceGradient(f, x, h), rtol, atol));
}

// Fills with standard normals from a fixed stream.
template <typename Derived>
void FillNormal(Eigen::MatrixBase<Derived>& m, std::uint64_t seed) {
  core::Rng rng(seed);
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      m(i, j) = static_cast<typename Derived::Scalar>(rng.Normal());
}

}  // namespace tailsafe::testing

#endif  // TAILSAFE_TESTS_TESTING_GRADIENT_CHECK_H_
