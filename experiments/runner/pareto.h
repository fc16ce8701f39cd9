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
};

struct ParetoPoint {
  std::string label;  // the run directory's name, or the group's key values
  std::vector<double> values;
  int runs = 1;  // runs behind the point
  bool on_front = false;
};

struct ParetoResult {
  std::vector<std::string> objectives;
  std::vector<ParetoPoint> points;
  std::vector<double> reference;
  bool reference_is_nadir = false;
  double hypervolume = 0;
};

// Throws UsageError for a bad objective, a run without the metric (naming both) or a reference
// of the wrong size.
ParetoResult ComputePareto(const std::vector<RunRecord>& runs, const ParetoRequest& request);
// Markdown: every point with its objectives and whether it is on the front, then the front's
// size and hypervolume.
std::string FormatPareto(const ParetoResult& result);
// The points, the front as a staircase and the reference, rendered by gnuplot (two objectives).
void PlotPareto(const ParetoResult& result, const std::string& out);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_PARETO_H_
