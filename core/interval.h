// Closed intervals of doubles with outward rounding, for enclosures that are sound in floating
// point (verification: the models' interval extensions, reachability).
//
// Every operation is computed to nearest and its lower (upper) end moved one ulp down (up): round
// to nearest errs by at most half an ulp, so the exact result of the operation on any points of
// the operands lies inside (Moore, Kearfott & Cloud 2009, "Introduction to interval analysis",
// ch. 3, with the outward step in place of directed rounding modes, which GCC may reorder
// without -frounding-math). sin and cos: their ends 4 ulp outwards (glibc documents at most 1-2
// ulp for them on x86-64), the extrema the interval contains exactly, [-1, 1] beyond a period.
#ifndef TAILSAFE_CORE_INTERVAL_H_
#define TAILSAFE_CORE_INTERVAL_H_

#include <algorithm>
#include <cmath>
#include <limits>

namespace tailsafe::core {

inline double RoundDown(double x, int ulps = 1) {
  for (int i = 0; i < ulps; ++i) x = std::nextafter(x, -std::numeric_limits<double>::infinity());
  return x;
}
inline double RoundUp(double x, int ulps = 1) {
  for (int i = 0; i < ulps; ++i) x = std::nextafter(x, std::numeric_limits<double>::infinity());
  return x;
}

struct Interval {
  double lo = 0, hi = 0;
  Interval() = default;
  Interval(double x) : lo(x), hi(x) {}  // NOLINT: a point converts implicitly, as in the models
  Interval(double l, double h) : lo(l), hi(h) {}
  double width() const { return hi - lo; }
  double mid() const { return 0.5 * (lo + hi); }
  bool contains(double x) const { return lo <= x && x <= hi; }
  bool contains(const Interval& o) const { return lo <= o.lo && o.hi <= hi; }
};

// The values static_cast<float>(x) takes for x in a: rounding to nearest is monotone, so they
// lie between the rounded ends (exactly representable as doubles). Through a volatile float:
// GCC 12 at -O2 folds the double -> float -> double round trip of a loop over intervals into a
// plain copy (seen in the vectorised loop of an observation box), which would drop the rounding.
inline double RoundToFloat(double x) {
  volatile float f = static_cast<float>(x);
  return static_cast<double>(f);
}
inline Interval RoundedToFloat(const Interval& a) {
  return {RoundToFloat(a.lo), RoundToFloat(a.hi)};
}

inline Interval Hull(const Interval& a, const Interval& b) {
  return {std::min(a.lo, b.lo), std::max(a.hi, b.hi)};
}

inline Interval operator+(const Interval& a, const Interval& b) {
  return {RoundDown(a.lo + b.lo), RoundUp(a.hi + b.hi)};
}
inline Interval operator-(const Interval& a, const Interval& b) {
  return {RoundDown(a.lo - b.hi), RoundUp(a.hi - b.lo)};
}
inline Interval operator-(const Interval& a) { return {-a.hi, -a.lo}; }
inline Interval operator*(const Interval& a, const Interval& b) {
  const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
  return {RoundDown(*std::min_element(p, p + 4)), RoundUp(*std::max_element(p, p + 4))};
}
// b must not contain 0.
inline Interval operator/(const Interval& a, const Interval& b) {
  const double p[4] = {a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi};
  if (b.lo <= 0 && b.hi >= 0)
    return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  return {RoundDown(*std::min_element(p, p + 4)), RoundUp(*std::max_element(p, p + 4))};
}

inline Interval Sqr(const Interval& a) {
  const double l = a.lo * a.lo, h = a.hi * a.hi;
  if (a.lo <= 0 && a.hi >= 0) return {0.0, RoundUp(std::max(l, h))};
  return {RoundDown(std::min(l, h)), RoundUp(std::max(l, h))};
}

// cos on [lo, hi]: the ends' values, 1 if a multiple of 2 pi lies inside, -1 if an odd multiple
// of pi does (tested with pi's double, which is below pi by 1.2e-16: the test admits a
// neighbourhood of 1e-9, which only widens the result).
inline Interval Cos(const Interval& a) {
  constexpr double kPi = 3.14159265358979323846;
  if (!(a.hi - a.lo < 2 * kPi)) return {-1.0, 1.0};
  const double c1 = std::cos(a.lo), c2 = std::cos(a.hi);
  Interval r{std::max(-1.0, RoundDown(std::min(c1, c2), 4)),
             std::min(1.0, RoundUp(std::max(c1, c2), 4))};
  const auto contains_multiple = [&](double offset) {  // k pi + offset... in units of 2 pi
    const double k = std::ceil((a.lo - offset) / (2 * kPi) - 1e-9);
    return offset + 2 * kPi * k <= a.hi + 1e-9;
  };
  if (contains_multiple(0)) r.hi = 1.0;
  if (contains_multiple(kPi)) r.lo = -1.0;
  return r;
}

// sin(x) = cos(x - pi / 2), with pi / 2 as an interval around its double.
inline Interval Sin(const Interval& a) {
  constexpr double kHalfPi = 1.57079632679489661923;
  return Cos(a - Interval(RoundDown(kHalfPi), RoundUp(kHalfPi)));
}

// An interval with enclosures of its first derivatives in up to kMax directions: forward-mode
// automatic differentiation over intervals (Moore et al. 2009, ch. 9), so that a model's code
// templated on the scalar yields boxes holding its value and its Jacobian at every point of a
// box. Each rule is the chain rule evaluated in interval arithmetic, which contains the rule's
// value at every point.
struct IntervalDual {
  static constexpr int kMax = 8;
  Interval v;
  Interval d[kMax] = {};
  IntervalDual() = default;
  IntervalDual(double x) : v(x) {}    // NOLINT: constants convert implicitly
  IntervalDual(Interval x) : v(x) {}  // NOLINT
};

inline IntervalDual operator+(const IntervalDual& a, const IntervalDual& b) {
  IntervalDual r(a.v + b.v);
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = a.d[i] + b.d[i];
  return r;
}
inline IntervalDual operator-(const IntervalDual& a, const IntervalDual& b) {
  IntervalDual r(a.v - b.v);
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = a.d[i] - b.d[i];
  return r;
}
inline IntervalDual operator-(const IntervalDual& a) {
  IntervalDual r(-a.v);
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = -a.d[i];
  return r;
}
inline IntervalDual operator*(const IntervalDual& a, const IntervalDual& b) {
  IntervalDual r(a.v * b.v);
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = a.d[i] * b.v + a.v * b.d[i];
  return r;
}
// b's value must not contain 0.
inline IntervalDual operator/(const IntervalDual& a, const IntervalDual& b) {
  IntervalDual r(a.v / b.v);
  const Interval b2 = b.v * b.v;
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = (a.d[i] * b.v - a.v * b.d[i]) / b2;
  return r;
}

// The double overloads, so that model code templated on the scalar runs on both.
inline double Sqr(double x) { return x * x; }
inline double Sin(double x) { return std::sin(x); }
inline double Cos(double x) { return std::cos(x); }
inline IntervalDual Sin(const IntervalDual& a) {
  IntervalDual r(Sin(a.v));
  const Interval c = Cos(a.v);
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = c * a.d[i];
  return r;
}
inline IntervalDual Cos(const IntervalDual& a) {
  IntervalDual r(Cos(a.v));
  const Interval sn = Sin(a.v);
  for (int i = 0; i < IntervalDual::kMax; ++i) r.d[i] = -(sn * a.d[i]);
  return r;
}

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_INTERVAL_H_
