// `tailsafe plot`: learning curves or bar charts per group of runs (the --group-by keys, e.g.
// algorithm, shield and limit), rendered by gnuplot (Debian's gnuplot-nox) to PNG or PDF.
// Curves: per group the interquartile mean over seeds of the episode return and cost against env
// steps (each run optionally smoothed by a trailing moving average), with a 95% stratified-
// bootstrap band (experiments/runner/stats.h), the cost limit dashed, ticks at round step counts.
// Bars: per group the IQM of the final evaluation's return and cost with 95% interval whiskers.
#ifndef TAILSAFE_EXPERIMENTS_PLOT_H_
#define TAILSAFE_EXPERIMENTS_PLOT_H_

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace tailsafe::experiments {

struct PlotRequest {
  std::vector<std::string> paths;       // run directories or folders of them
  std::string out;                      // FILE.png or FILE.pdf
  std::string kind = "curves";          // curves: return and cost against steps; bars: per group
  std::string group_by = "train.algo";  // comma-separated config keys of a line or bar
  int smooth = 1;                       // curves: trailing moving average over this many rows
  int bootstrap_reps = 2000;            // per band point or whisker
};
// Renders the plot (written atomically); throws UsageError for bad paths, names or options.
void Plot(const PlotRequest& request);

// A reachable tube (tailsafe verify) of some state entries against time: per entry one panel
// with the tube's band, the safe set's limits on that entry, sampled trajectories (thin) and the
// counterexample's (thick, red). Rows: per control step, per entry.
struct TubePlot {
  std::string out, title, tube_label = "reachable tube";
  double dt = 1;
  std::vector<int> entries;    // model-state entries shown
  std::vector<double> limits;  // horizontal lines (on the entry of the same barrier)
  std::vector<std::vector<std::pair<double, double>>> tube;    // [step][entry] (lo, hi)
  std::vector<std::vector<std::vector<double>>> trajectories;  // [trajectory][step][entry]
  std::vector<std::vector<double>> counterexample;             // [step][entry]
};
void PlotTube(const TubePlot& plot);

// A gnuplot job: a temporary directory for its data files, the terminal for out's extension
// (.png or .pdf; with gif_delay_cs > 0 an animated .gif, that many 1/100 s per frame; anything
// else is a UsageError naming command), and Render, which writes out atomically (a partial file
// never takes its name).
class Gnuplot {
 public:
  Gnuplot(const std::string& command, const std::filesystem::path& out, int width_px, int height_px,
          int gif_delay_cs = 0);
  ~Gnuplot();
  Gnuplot(const Gnuplot&) = delete;
  Gnuplot& operator=(const Gnuplot&) = delete;
  const std::filesystem::path& tmp() const { return tmp_; }
  std::ostringstream script;
  void Render();

 private:
  std::filesystem::path out_, tmp_, part_;
};

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_PLOT_H_
