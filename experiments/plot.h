// `tailsafe plot`: learning curves (return and cost against env steps, the cost limit drawn) or
// bar charts of a table's groups, rendered by gnuplot (Debian's gnuplot-nox) to PNG or PDF.
#ifndef TAILSAFE_EXPERIMENTS_PLOT_H_
#define TAILSAFE_EXPERIMENTS_PLOT_H_

#include <string>
#include <vector>

namespace tailsafe::experiments {

int PlotCommand(const std::vector<std::string>& args);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_PLOT_H_
