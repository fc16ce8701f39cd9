#include "experiments/runner/plot.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "experiments/runner/errors.h"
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

std::string Escape(std::string s) {
  for (std::size_t p = 0; (p = s.find('_', p)) != std::string::npos; p += 2)
    s.replace(p, 1, "\\\\_");
  return s;
}

}  // namespace

void Plot(const PlotRequest& request) {
  if (request.paths.empty())
    throw UsageError("tailsafe plot: give at least one run or sweep directory");
  if (request.out.empty()) throw UsageError("tailsafe plot: --out FILE.png|FILE.pdf is required");
  const fs::path out = request.out;
  const std::string ext = out.extension().string();
  if (ext != ".png" && ext != ".pdf")
    throw UsageError("tailsafe plot: --out '" + out.string() + "' must end in .png or .pdf");
  const std::string kind = request.kind;
  if (kind != "curves" && kind != "bars")
    throw UsageError("tailsafe plot: --kind must be curves or bars, got '" + kind + "'");
  const std::vector<RunRecord> runs = CollectRuns(request.paths);

  char tmpl[] = "/tmp/tailsafe_plot_XXXXXX";
  if (!::mkdtemp(tmpl)) throw std::runtime_error("cannot create a temporary directory for gnuplot");
  const fs::path tmp = tmpl;
  std::ostringstream gp;
  gp << (ext == ".png" ? "set terminal pngcairo size 1200,500 font ',10'\n"
                       : "set terminal pdfcairo size 10in,4in\n");
  const fs::path part = out.string() + ".tmp." + std::to_string(::getpid()) + ext;
  gp << "set output '" << part.string() << "'\nset grid\nset key outside right\n";
  if (kind == "curves") {
    double limit = NAN;
    std::vector<std::string> plots_r, plots_c;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const auto cols = ReadCsv(fs::path(runs[i].dir) / "progress.csv");
      const fs::path data = tmp / ("run" + std::to_string(i) + ".dat");
      std::ofstream f(data);
      const auto& step = cols.at("step");
      for (std::size_t k = 0; k < step.size(); ++k) {
        const double r = cols.count("return_mean") ? cols.at("return_mean")[k] : NAN;
        const double c = cols.count("cost_mean") ? cols.at("cost_mean")[k] : NAN;
        f << step[k] << ' ' << (std::isfinite(r) ? std::to_string(r) : "NaN") << ' '
          << (std::isfinite(c) ? std::to_string(c) : "NaN") << '\n';
      }
      const auto opt = [&](const char* k) {
        auto it = runs[i].options.find(k);
        return it == runs[i].options.end() ? std::string("?") : it->second;
      };
      const std::string shield = opt("shield.name");
      const std::string label =
          Escape(opt("train.algo") + (shield == "?" || shield == "none" ? "" : " + " + shield) +
                 " s" + opt("train.seed"));
      plots_r.push_back("'" + data.string() + "' using 1:2 with lines title '" + label + "'");
      plots_c.push_back("'" + data.string() + "' using 1:3 with lines title '" + label + "'");
      if (runs[i].options.count("train.cost_limit"))
        limit = std::strtod(runs[i].options.at("train.cost_limit").c_str(), nullptr);
    }
    gp << "set datafile missing 'NaN'\nset multiplot layout 1,2\nset xlabel 'env steps'\nset "
          "format x '%.1s%c'\n";
    gp << "set title 'episode return'\nplot ";
    for (std::size_t i = 0; i < plots_r.size(); ++i) gp << (i ? ", " : "") << plots_r[i];
    gp << "\nset title 'episode cost'\nplot ";
    for (std::size_t i = 0; i < plots_c.size(); ++i) gp << (i ? ", " : "") << plots_c[i];
    if (std::isfinite(limit))
      gp << ", " << limit << " with lines dashtype 2 linewidth 2 lc rgb 'red' title 'cost limit'";
    gp << "\nunset multiplot\n";
  } else {
    // One bar per combination of the --group-by keys (comma-separated), labelled "v1 / v2".
    std::vector<std::string> keys;
    std::stringstream list(request.group_by);
    for (std::string k; std::getline(list, k, ',');) keys.push_back(k);
    std::vector<std::string> order;
    std::map<std::string, std::vector<const RunRecord*>> groups;
    for (const RunRecord& r : runs) {
      std::string g;
      for (const std::string& k : keys) {
        const auto it = r.options.find(k);
        g += (g.empty() ? "" : " / ") + (it == r.options.end() ? std::string("-") : it->second);
      }
      if (!groups.count(g)) order.push_back(g);
      groups[g].push_back(&r);
    }
    const fs::path data = tmp / "bars.dat";
    std::ofstream f(data);
    for (const std::string& g : order) {
      double ret = 0, cost = 0;
      for (const RunRecord* r : groups[g]) {
        ret += r->metrics.count("return_mean") ? r->metrics.at("return_mean") : 0;
        cost += r->metrics.count("cost_mean") ? r->metrics.at("cost_mean") : 0;
      }
      f << '"' << Escape(g) << "\" " << ret / groups[g].size() << ' ' << cost / groups[g].size()
        << '\n';
    }
    f.close();
    gp << "set style data histograms\nset style fill solid 0.8 border -1\nset boxwidth 0.8\nset "
          "yrange [0:*]\n"
          "set multiplot layout 1,2\n";
    gp << "set title 'mean episode return'\nplot '" << data.string()
       << "' using 2:xtic(1) notitle\n";
    gp << "set title 'mean episode cost'\nplot '" << data.string()
       << "' using 3:xtic(1) notitle\nunset multiplot\n";
  }
  gp << "unset output\n";
  const fs::path script = tmp / "plot.gp";
  std::ofstream(script) << gp.str();
  const std::string cmd =
      "gnuplot '" + script.string() + "' 2>'" + (tmp / "gnuplot.err").string() + "'";
  const int status = std::system(cmd.c_str());
  std::string err;
  {
    std::ifstream e(tmp / "gnuplot.err");
    std::getline(e, err);
  }
  fs::remove_all(tmp);
  if (status != 0 || !fs::exists(part) || fs::file_size(part) == 0) {
    fs::remove(part);
    throw std::runtime_error("gnuplot failed to write '" + out.string() + "'" +
                             (err.empty() ? "" : ": " + err) +
                             " (is gnuplot installed? scripts/setup.sh installs gnuplot-nox)");
  }
  fs::rename(part, out);
  std::printf("wrote %s (%zu runs)\n", out.string().c_str(), runs.size());
}

}  // namespace tailsafe::experiments
