// `tailsafe plot`: learning curves (return and cost against env steps, the cost limit drawn) or
// bar charts of a table's groups, rendered by gnuplot (Debian's gnuplot-nox) to PNG or PDF.
#ifndef TAILSAFE_EXPERIMENTS_PLOT_H_
#define TAILSAFE_EXPERIMENTS_PLOT_H_

#include <string>
#include <vector>

namespace tailsafe::experiments {

struct PlotRequest {
  std::vector<std::string> paths;       // run directories or folders of them
  std::string out;                      // FILE.png or FILE.pdf
  std::string kind = "curves";          // curves: return and cost against steps; bars: per group
  std::string group_by = "train.algo";  // bars: comma-separated config keys of a bar
};
// Renders the plot (written atomically); throws UsageError for bad paths, names or options.
void Plot(const PlotRequest& request);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_PLOT_H_
