#include "experiments/runner/plot.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "experiments/runner/errors.h"
#include "experiments/runner/pareto.h"
#include "experiments/runner/stats.h"
#include "experiments/runner/table.h"

namespace tailsafe::experiments {
namespace fs = std::filesystem;

namespace {

// Columns of a progress.csv by name.
std::map<std::string, std::vector<double>> ReadCsv(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw UsageError("cannot read '" + file.string() + "'");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream header(line);
  for (std::string n; std::getline(header, n, ',');) names.push_back(n);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream row(line);
    std::size_t i = 0;
    for (std::string v; std::getline(row, v, ',') && i < names.size(); ++i)
      cols[names[i]].push_back(v == "nan" ? NAN : std::strtod(v.c_str(), nullptr));
  }
  return cols;
}

// The IQM of values grouped by task and its 95% stratified-bootstrap interval.
struct Estimate {
  double iqm = NAN, lo = NAN, hi = NAN;
};
Estimate Iqm(const std::map<std::string, std::vector<double>>& by_task, int reps) {
  std::vector<std::vector<double>> strata;
  std::vector<double> all;
  for (const auto& [task, v] : by_task)
    if (!v.empty()) strata.push_back(v), all.insert(all.end(), v.begin(), v.end());
  Estimate e;
  if (all.empty()) return e;
  e.iqm = InterquartileMean(all);
  const Interval ci = StratifiedBootstrap(
      strata, [](const std::vector<double>& x) { return InterquartileMean(x); }, 0.95, reps);
  e.lo = ci.lo, e.hi = ci.hi;
  return e;
}

// A round tick step for [0, max]: 1, 2 or 5 times a power of ten, about 5 ticks.
double TickStep(double max) {
  if (!(max > 0)) return 1;
  const double raw = max / 5, p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

std::string Num(double v) { return std::isfinite(v) ? std::to_string(v) : "NaN"; }

}  // namespace

Gnuplot::Gnuplot(const std::string& command, const fs::path& out, int width_px, int height_px,
                 int gif_delay_cs)
    : out_(out) {
  const std::string ext = out.extension().string();
  if (gif_delay_cs > 0 ? ext != ".gif" : ext != ".png" && ext != ".pdf")
    throw UsageError(command + ": --out '" + out.string() + "' must end in " +
                     (gif_delay_cs > 0 ? ".gif" : ".png or .pdf"));
  char tmpl[] = "/tmp/tailsafe_plot_XXXXXX";
  if (!::mkdtemp(tmpl)) throw std::runtime_error("cannot create a temporary directory for gnuplot");
  tmp_ = tmpl;
  part_ = out.string() + ".tmp." + std::to_string(::getpid()) + ext;
  if (ext == ".gif")
    script << "set terminal gif animate delay " << gif_delay_cs << " size " << width_px << ","
           << height_px << " small\n";
  else if (ext == ".png")
    script << "set terminal pngcairo size " << width_px << "," << height_px << " font ',10'\n";
  else
    script << "set terminal pdfcairo size " << width_px / 120.0 << "in," << height_px / 120.0
           << "in\n";
  script << "set output '" << part_.string() << "'\n";
}

Gnuplot::~Gnuplot() {
  std::error_code ec;
  fs::remove_all(tmp_, ec);
}

void Gnuplot::Render() {
  script << "unset output\n";
  const fs::path file = tmp_ / "plot.gp";
  std::ofstream(file) << script.str();
  const std::string cmd =
      "gnuplot '" + file.string() + "' 2>'" + (tmp_ / "gnuplot.err").string() + "'";
  const int status = std::system(cmd.c_str());
  std::string err;
  {
    std::ifstream e(tmp_ / "gnuplot.err");
    std::getline(e, err);
  }
  if (status != 0 || !fs::exists(part_) || fs::file_size(part_) == 0) {
    fs::remove(part_);
    throw std::runtime_error("gnuplot failed to write '" + out_.string() + "'" +
                             (err.empty() ? "" : ": " + err) +
                             " (is gnuplot installed? scripts/setup.sh installs gnuplot-nox)");
  }
  fs::rename(part_, out_);
}

void Plot(const PlotRequest& request) {
  if (request.paths.empty())
    throw UsageError("tailsafe plot: give at least one run or sweep directory");
  if (request.out.empty()) throw UsageError("tailsafe plot: --out FILE.png|FILE.pdf is required");
  const fs::path out = request.out;
  const std::string kind = request.kind;
  if (kind != "curves" && kind != "bars")
    throw UsageError("tailsafe plot: --kind must be curves or bars, got '" + kind + "'");
  const std::vector<RunRecord> runs = CollectRuns(request.paths);

  Gnuplot job("tailsafe plot", out, 1200, 560);
  std::ostringstream& gp = job.script;
  const fs::path& tmp = job.tmp();
  gp << "set grid\nset key outside below\n";
  const RunGroups groups = GroupRuns(runs, SplitCommaList(request.group_by));
  gp << "set termoption noenhanced\nset style fill transparent solid 0.2 noborder\n";
  if (kind == "curves") {
    double limit = NAN, max_step = 0;
    std::vector<std::string> plots_r, plots_c;
    for (std::size_t g = 0; g < groups.order.size(); ++g) {
      const std::string& name = groups.order[g];
      // Per run: its (smoothed) return and cost rows; the group's rows are the shortest run's.
      std::vector<std::vector<double>> steps, ret, cost;
      std::vector<std::string> task;
      for (const RunRecord* r : groups.runs.at(name)) {
        if (r->failed) continue;
        const auto cols = ReadCsv(fs::path(r->dir) / "progress.csv");
        const auto col = [&](const char* k) {
          return cols.count(k) ? cols.at(k) : std::vector<double>(cols.at("step").size(), NAN);
        };
        const auto smooth = [&](const std::vector<double>& v) {
          std::vector<double> out(v.size(), NAN);
          for (std::size_t k = 0; k < v.size(); ++k) {
            double s = 0;
            int n = 0;
            for (std::size_t j = k + 1 - std::min<std::size_t>(k + 1, request.smooth); j <= k; ++j)
              if (std::isfinite(v[j])) s += v[j], ++n;
            out[k] = n ? s / n : NAN;
          }
          return out;
        };
        steps.push_back(cols.at("step"));
        ret.push_back(smooth(col("return_mean")));
        cost.push_back(smooth(col("cost_mean")));
        task.push_back(TaskOf(*r));
        if (r->options.count("train.cost_limit"))
          limit = std::strtod(r->options.at("train.cost_limit").c_str(), nullptr);
      }
      if (steps.empty()) continue;
      std::size_t rows = steps[0].size();
      for (const auto& s : steps) rows = std::min(rows, s.size());
      const fs::path data = tmp / ("group" + std::to_string(g) + ".dat");
      std::ofstream f(data);
      for (std::size_t k = 0; k < rows; ++k) {
        std::map<std::string, std::vector<double>> r_by, c_by;
        for (std::size_t i = 0; i < steps.size(); ++i) {
          if (std::isfinite(ret[i][k])) r_by[task[i]].push_back(ret[i][k]);
          if (std::isfinite(cost[i][k])) c_by[task[i]].push_back(cost[i][k]);
        }
        const Estimate er = Iqm(r_by, request.bootstrap_reps);
        const Estimate ec = Iqm(c_by, request.bootstrap_reps);
        f << steps[0][k] << ' ' << Num(er.iqm) << ' ' << Num(er.lo) << ' ' << Num(er.hi) << ' '
          << Num(ec.iqm) << ' ' << Num(ec.lo) << ' ' << Num(ec.hi) << '\n';
        max_step = std::max(max_step, steps[0][k]);
      }
      const std::string label = name + " (" + std::to_string(steps.size()) + " seeds)";
      const std::string lc = " lc " + std::to_string(g + 1);
      plots_r.push_back("'" + data.string() + "' using 1:3:4 with filledcurves" + lc +
                        " notitle, '" + data.string() + "' using 1:2 with lines lw 2" + lc +
                        " title '" + label + "'");
      plots_c.push_back("'" + data.string() + "' using 1:6:7 with filledcurves" + lc +
                        " notitle, '" + data.string() + "' using 1:5 with lines lw 2" + lc +
                        " title '" + label + "'");
    }
    gp << "set datafile missing 'NaN'\nset multiplot layout 1,2\nset xlabel 'env steps'\n"
       << "set xtics 0, " << TickStep(max_step)
       << "\nset format x '%.0s%c'\nset xrange [0:" << max_step << "]\n";
    gp << "set title 'episode return (IQM over seeds, 95% bootstrap band)'\nplot ";
    for (std::size_t i = 0; i < plots_r.size(); ++i) gp << (i ? ", " : "") << plots_r[i];
    gp << "\nset title 'episode cost (IQM over seeds, 95% bootstrap band)'\nplot ";
    for (std::size_t i = 0; i < plots_c.size(); ++i) gp << (i ? ", " : "") << plots_c[i];
    if (std::isfinite(limit))
      gp << ", " << limit << " with lines dashtype 2 linewidth 2 lc rgb 'red' title 'cost limit "
         << limit << "'";
    gp << "\nunset multiplot\n";
  } else {
    // One bar per group: the IQM of the final evaluation, with its 95% interval as whiskers.
    const fs::path data = tmp / "bars.dat";
    std::ofstream f(data);
    double limit = NAN;
    for (const std::string& g : groups.order) {
      std::map<std::string, std::vector<double>> r_by, c_by;
      for (const RunRecord* r : groups.runs.at(g)) {
        if (r->failed) continue;
        if (r->metrics.count("return_mean"))
          r_by[TaskOf(*r)].push_back(r->metrics.at("return_mean"));
        if (r->metrics.count("cost_mean")) c_by[TaskOf(*r)].push_back(r->metrics.at("cost_mean"));
        if (r->options.count("train.cost_limit"))
          limit = std::strtod(r->options.at("train.cost_limit").c_str(), nullptr);
      }
      const Estimate er = Iqm(r_by, request.bootstrap_reps);
      const Estimate ec = Iqm(c_by, request.bootstrap_reps);
      f << '"' << g << "\" " << Num(er.iqm) << ' ' << Num(er.lo) << ' ' << Num(er.hi) << ' '
        << Num(ec.iqm) << ' ' << Num(ec.lo) << ' ' << Num(ec.hi) << '\n';
    }
    f.close();
    gp << "set style data histograms\nset style histogram errorbars gap 2 lw 1.5\n"
          "set style fill solid 0.7 border -1\nset boxwidth 0.8\nset xtics rotate by -30\n"
          "set datafile missing 'NaN'\nset multiplot layout 1,2\n";
    gp << "set title 'final return (IQM, 95% interval)'\nset yrange [*:*]\nplot '" << data.string()
       << "' using 2:3:4:xtic(1) notitle lc 1\n";
    gp << "set title 'final cost (IQM, 95% interval)'\nset yrange [0:*]\nplot '" << data.string()
       << "' using 5:6:7:xtic(1) notitle lc 2";
    if (std::isfinite(limit))
      gp << ", " << limit << " with lines dashtype 2 linewidth 2 lc rgb 'red' title 'cost limit'";
    gp << "\nunset multiplot\n";
  }
  job.Render();
  std::printf("wrote %s (%zu runs)\n", out.string().c_str(), runs.size());
}

void PlotPareto(const ParetoResult& result, const std::string& out_name) {
  if (result.objectives.size() != 2)
    throw UsageError("tailsafe pareto: --out draws two objectives, got " +
                     std::to_string(result.objectives.size()));
  Gnuplot job("tailsafe pareto", out_name, 900, 640);
  std::ostringstream& gp = job.script;
  const fs::path all = job.tmp() / "points.dat", front = job.tmp() / "front.dat";
  {
    std::ofstream a(all), f(front);
    std::vector<const ParetoPoint*> on;
    for (const ParetoPoint& p : result.points) {
      a << Num(p.values[0]) << ' ' << Num(p.values[1]) << '\n';
      if (p.on_front) on.push_back(&p);
    }
    // The front as a staircase: by the first objective descending, the second rises.
    std::sort(on.begin(), on.end(), [](const ParetoPoint* x, const ParetoPoint* y) {
      return x->values[0] > y->values[0];
    });
    for (const ParetoPoint* p : on)
      f << Num(p->values[0]) << ' ' << Num(p->values[1]) << " \"" << p->label << "\"\n";
  }
  char hv[64];
  std::snprintf(hv, sizeof hv, "%.4g", result.hypervolume);
  gp << "set grid\nset key outside below\nset termoption noenhanced\n"
     << "set xlabel '" << result.objectives[0] << "'\nset ylabel '" << result.objectives[1]
     << "'\nset title 'Pareto front ("
     << std::count_if(result.points.begin(), result.points.end(),
                      [](const ParetoPoint& p) { return p.on_front; })
     << " of " << result.points.size() << " points), hypervolume " << hv << "'\n"
     << "set offsets graph 0.05, graph 0.05, graph 0.05, graph 0.05\n"
     << "plot '" << all.string() << "' using 1:2 with points pt 7 ps 0.8 lc rgb '#999999' title "
     << "'points', '" << front.string()
     << "' using 1:2 with steps lw 2 lc rgb '#1f77b4' title 'front', '" << front.string()
     << "' using 1:2 with points pt 7 ps 1.2 lc rgb '#1f77b4' notitle, '" << front.string()
     << "' using 1:2:3 with labels offset 1,0.8 left notitle, '-' using 1:2 with points pt 2 ps 2 "
     << "lc rgb 'red' title 'reference'\n"
     << Num(result.reference[0]) << ' ' << Num(result.reference[1]) << "\ne\n";
  job.Render();
  std::printf("wrote %s (%zu points)\n", out_name.c_str(), result.points.size());
}

void PlotTube(const TubePlot& p) {
  const int panels = static_cast<int>(p.entries.size());
  Gnuplot job("tailsafe verify", p.out, 900, 360 * std::max(1, panels));
  std::ostringstream& gp = job.script;
  const fs::path& tmp = job.tmp();
  gp << "set termoption noenhanced\nset grid\nset key outside below\n"
     << "set style fill transparent solid 0.3 noborder\nset xlabel 'time [s]'\n";
  if (panels > 1) gp << "set multiplot layout " << panels << ",1 title '" << p.title << "'\n";
  for (int e = 0; e < panels; ++e) {
    const fs::path data = tmp / ("tube" + std::to_string(e) + ".dat");
    {
      std::ofstream f(data);
      for (std::size_t k = 0; k < p.tube.size(); ++k)
        f << k * p.dt << ' ' << Num(p.tube[k][e].first) << ' ' << Num(p.tube[k][e].second) << '\n';
    }
    const fs::path traj = tmp / ("traj" + std::to_string(e) + ".dat");
    {
      std::ofstream f(traj);
      for (const auto& t : p.trajectories) {
        for (std::size_t k = 0; k < t.size(); ++k) f << k * p.dt << ' ' << Num(t[k][e]) << '\n';
        f << "\n";
      }
    }
    const fs::path cex = tmp / ("cex" + std::to_string(e) + ".dat");
    {
      std::ofstream f(cex);
      for (std::size_t k = 0; k < p.counterexample.size(); ++k)
        f << k * p.dt << ' ' << Num(p.counterexample[k][e]) << '\n';
    }
    if (panels == 1) gp << "set title '" << p.title << "'\n";
    gp << "set ylabel 'state entry " << p.entries[e] << "'\n";
    std::string cmd = "plot '" + data.string() +
                      "' using 1:2:3 with filledcurves lc rgb '#4477aa' title '" + p.tube_label +
                      "'";
    bool first = true;
    for (double limit : p.limits) {
      cmd += ", " + Num(limit) + " with lines lw 2 dt 2 lc rgb '#cc3311' " +
             (first ? "title 'safe-set boundary'" : "notitle");
      first = false;
    }
    if (!p.trajectories.empty())
      cmd += ", '" + traj.string() +
             "' using 1:2 with lines lw 1 lc rgb '#555555' title 'simulator replays'";
    if (!p.counterexample.empty())
      cmd += ", '" + cex.string() +
             "' using 1:2 with lines lw 3 lc rgb '#ee3377' title 'counterexample (simulator)'";
    gp << cmd << "\n";
  }
  if (panels > 1) gp << "unset multiplot\n";
  job.Render();
}

}  // namespace tailsafe::experiments
