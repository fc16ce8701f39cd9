#include "experiments/runner/stats.h"

#include <algorithm>
#include <cmath>

#include "core/rng.h"

namespace tailsafe::experiments {

double InterquartileMean(std::vector<double> x) {
  if (x.empty()) return NAN;
  std::sort(x.begin(), x.end());
  const std::size_t cut = x.size() / 4;  // scipy: int(0.25 * n)
  double s = 0;
  for (std::size_t i = cut; i < x.size() - cut; ++i) s += x[i];
  return s / static_cast<double>(x.size() - 2 * cut);
}

double Mean(const std::vector<double>& x) {
  if (x.empty()) return NAN;
  double s = 0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

double SampleStd(const std::vector<double>& x) {
  if (x.size() < 2) return 0;
  const double m = Mean(x);
  double s = 0;
  for (double v : x) s += (v - m) * (v - m);
  return std::sqrt(s / static_cast<double>(x.size() - 1));
}

Interval StratifiedBootstrap(const std::vector<std::vector<double>>& strata,
                             const Statistic& statistic, double confidence, int reps,
                             std::uint64_t seed) {
  std::size_t total = 0;
  for (const auto& s : strata) total += s.size();
  if (total == 0 || reps < 1) return {NAN, NAN};
  core::Rng rng(seed);
  std::vector<double> sample(total), stats(static_cast<std::size_t>(reps));
  for (int r = 0; r < reps; ++r) {
    std::size_t k = 0;
    for (const auto& s : strata)
      for (std::size_t i = 0; i < s.size(); ++i) sample[k++] = s[rng.UniformInt(s.size())];
    stats[static_cast<std::size_t>(r)] = statistic(sample);
  }
  std::sort(stats.begin(), stats.end());
  // Percentiles by linear interpolation between order statistics (numpy's default).
  const auto quantile = [&](double q) {
    const double pos = q * static_cast<double>(reps - 1);
    const auto lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, stats.size() - 1);
    return stats[lo] + (pos - static_cast<double>(lo)) * (stats[hi] - stats[lo]);
  };
  const double tail = (1 - confidence) / 2;
  return {quantile(tail), quantile(1 - tail)};
}

Interval WilsonInterval(int k, int n) {
  if (n <= 0) return {NAN, NAN};
  constexpr double z = 1.959963984540054;  // the 97.5% normal quantile
  const double nn = n, p = k / nn, z2 = z * z;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

}  // namespace tailsafe::experiments
