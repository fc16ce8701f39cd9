// `tailsafe bench`: throughput figures of the hot paths, measured on one core.
//
// Each case is timed by repeating its body until a repetition lasts about 0.1 s, then taking the
// median over 7 repetitions (after a warm-up). Figures use the report's benchmark names, e.g.
// mlp_fwd_bwd/batch=256 in samples/s.
#ifndef TAILSAFE_EXPERIMENTS_BENCH_H_
#define TAILSAFE_EXPERIMENTS_BENCH_H_

#include <functional>
#include <string>
#include <vector>

namespace tailsafe::experiments {

struct BenchFigure {
  std::string name;
  double value;
  std::string unit;
};

struct BenchCase {
  std::string name;  // matched by --filter (substring)
  std::function<std::vector<BenchFigure>()> run;
};

std::vector<BenchCase> AllBenchCases();
// One line of `tailsafe bench --json`: {"name": ..., "value": ..., "unit": ...}.
std::string BenchFigureJson(const BenchFigure& figure);

// Median seconds per call of body over repetitions of about rep_seconds each.
double MedianSecondsPerCall(const std::function<void()>& body, double rep_seconds = 0.1,
                            int reps = 7);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_BENCH_H_
