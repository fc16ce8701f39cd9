// Small numerically stable scalar functions shared by the policies.
#ifndef TAILSAFE_CORE_STABLE_MATH_H_
#define TAILSAFE_CORE_STABLE_MATH_H_

#include <Eigen/Core>
#include <cmath>

namespace tailsafe::core {

inline constexpr double kHalfLog2Pi = 0.91893853320467274178;  // log(2 pi) / 2
inline constexpr double kLog2 = 0.69314718055994530942;

// log(1 + exp(x)) without overflow.
template <typename S>
S Softplus(S x) {
  return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
}

// log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), stable for large |u|
// (the tanh change of variables, Haarnoja et al. 2018, appendix C, eq. 21).
template <typename S>
S LogOneMinusTanhSq(S u) {
  return S(2) * (S(kLog2) - u - Softplus(S(-2) * u));
}

// log sum_i exp(x_i), shifted by the maximum so that no term overflows.
template <typename Derived>
typename Derived::Scalar LogSumExp(const Eigen::DenseBase<Derived>& x) {
  const typename Derived::Scalar m = x.maxCoeff();
  return m + std::log((x.derived().array() - m).exp().sum());
}

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_STABLE_MATH_H_
