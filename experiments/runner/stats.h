// Statistics over seeds for tables and figures, after rliable (Agarwal, Schwarzer, Castro,
// Courville & Bellemare 2021, "Deep Reinforcement Learning at the Edge of the Statistical
// Precipice"): the interquartile mean, percentile confidence intervals from the stratified
// bootstrap (runs resampled with replacement within each stratum, e.g. each task), and the Wilson
// score interval of a proportion (Wilson 1927), for the fraction of seeds that meet the limit.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_STATS_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_STATS_H_

#include <cstdint>
#include <functional>
#include <vector>

namespace tailsafe::experiments {

// The mean of the middle 50%: floor(n / 4) values cut from each end of the sorted sample (as
// scipy.stats.trim_mean(x, 0.25), which rliable's IQM calls). NaN for an empty sample.
double InterquartileMean(std::vector<double> x);
double Mean(const std::vector<double>& x);
// The sample standard deviation (n - 1); 0 for one value.
double SampleStd(const std::vector<double>& x);

struct Interval {
  double lo = 0, hi = 0;
};

// A statistic of the pooled strata (its argument: every stratum's values, concatenated).
using Statistic = std::function<double(const std::vector<double>&)>;

// The percentile interval at `confidence` of the statistic over `reps` stratified bootstrap
// resamples (each stratum resampled with replacement at its own size), from a seeded stream.
Interval StratifiedBootstrap(const std::vector<std::vector<double>>& strata,
                             const Statistic& statistic, double confidence = 0.95, int reps = 20000,
                             std::uint64_t seed = 1);

// The Wilson score interval of k successes in n trials at 95% (z = 1.959964).
Interval WilsonInterval(int k, int n);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_STATS_H_
