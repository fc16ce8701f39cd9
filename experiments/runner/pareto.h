// `tailsafe pareto`: the Pareto front of runs, or of groups of runs, over chosen metrics of their
// evaluations, with its exact hypervolume (algos/pareto.h: every objective maximised, so a cost
// enters negated, "-cost_mean") and an optional figure of the front for two objectives.
// A group's point is the interquartile mean over its seeds of each objective (rliable's
// aggregate, as in `tailsafe table`). Without a reference point the hypervolume is taken against
// the nadir of the points (their componentwise minimum): a number that only compares fronts
// measured against the same points; give --ref for numbers comparable across calls.
#ifndef TAILSAFE_EXPERIMENTS_PARETO_H_
#define TAILSAFE_EXPERIMENTS_PARETO_H_

#include <string>
#include <vector>

#include "experiments/runner/table.h"

namespace tailsafe::experiments {

struct ParetoRequest {
  std::vector<std::string> paths;                                       // runs or folders of them
  std::vector<std::string> objectives = {"return_mean", "-cost_mean"};  // metric keys, "-": negated
  std::vector<std::string> group_by;  // option keys of a point; empty: one point per run
  std::vector<double> reference;      // one value per objective; empty: the nadir of the points
  std::string out;                    // optional FILE.png or FILE.pdf (two objectives)
  bool per_seed = false;              // also each seed's front and hypervolume (needs reference)
};

struct ParetoPoint {
  std::string label;  // the run directory's name, or the group's key values
  std::vector<double> values;
  int runs = 1;  // runs behind the point
  bool on_front = false;
};

// The hypervolume of each seed's own front, per group (--per-seed): the spread over seeds of
// what a method's runs reach, with the mean and its 95% percentile-bootstrap interval.
struct SeedHypervolumes {
  std::string group;
  std::vector<std::pair<std::string, double>> seeds;  // train.seed, hypervolume of its front
  double mean = 0, lo = 0, hi = 0;
};

struct ParetoResult {
  std::vector<std::string> objectives;
  std::vector<ParetoPoint> points;
  std::vector<double> reference;
  bool reference_is_nadir = false;
  double hypervolume = 0;
  std::vector<SeedHypervolumes> per_seed;
};

// A weight-conditioned run (a run directory with front.json) stands for one record per point of
// its front: its options with mo.weights set to the point's weights, the point's metrics. Other
// runs pass unchanged. Separate runs per weight carry mo.weights in their config.ini, so
// --group-by mo.weights,... places both kinds the same way.
std::vector<RunRecord> ExpandFronts(std::vector<RunRecord> runs);

// Throws UsageError for a bad objective, a run without the metric (naming both), a reference
// of the wrong size, or per_seed without a reference. With per_seed, the groups are those of
// group_by without mo.weights, and a seed's front holds every run of the group with that
// train.seed.
ParetoResult ComputePareto(const std::vector<RunRecord>& runs, const ParetoRequest& request);
// Markdown: every point with its objectives and whether it is on the front, then the front's
// size and hypervolume.
std::string FormatPareto(const ParetoResult& result);
// The points, the front as a staircase and the reference, rendered by gnuplot (two objectives).
void PlotPareto(const ParetoResult& result, const std::string& out);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_PARETO_H_
