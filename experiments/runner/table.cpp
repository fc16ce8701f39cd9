#include "experiments/runner/table.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/stats.h"

namespace tailsafe::experiments {
namespace fs = std::filesystem;

namespace {

std::map<std::string, std::string> ReadOptions(const fs::path& ini) {
  Config c;
  c.LoadIni(ini.string());
  return c.given();
}

void Collect(const fs::path& p, std::vector<RunRecord>* runs) {
  if (fs::exists(p / "summary.json") && fs::exists(p / "config.ini")) {
    RunRecord r;
    r.dir = p.string();
    r.options = ReadOptions(p / "config.ini");
    r.metrics = ReadJsonNumbers(p / "summary.json");
    if (fs::exists(p / "eval.json"))
      for (const auto& [k, v] : ReadJsonNumbers(p / "eval.json")) r.metrics[k] = v;
    runs->push_back(std::move(r));
    return;
  }
  std::vector<fs::path> children;
  for (const auto& entry : fs::directory_iterator(p))
    if (entry.is_directory()) children.push_back(entry.path());
  std::sort(children.begin(), children.end());
  for (const fs::path& c : children) Collect(c, runs);
}

std::string Fixed(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

// One cell: the values of the group's runs (per stratum: the runs of one task).
std::string Cell(const std::vector<std::vector<double>>& strata, double scale,
                 const TableOptions& o) {
  std::vector<double> all;
  for (const auto& s : strata)
    for (double x : s) all.push_back(x * scale);
  if (all.empty()) return "-";
  if (o.stat == "seeds") {
    std::string out;
    for (double x : all) out += (out.empty() ? "" : ", ") + Fixed(x);
    return out;
  }
  if (o.stat == "mean") {
    const char* pm = o.format == "latex" ? " $\\pm$ " : o.format == "md" ? " ± " : " +- ";
    return Fixed(Mean(all)) + pm + Fixed(SampleStd(all));
  }
  std::vector<std::vector<double>> scaled = strata;
  for (auto& s : scaled)
    for (double& x : s) x *= scale;
  const Interval ci = StratifiedBootstrap(
      scaled, [](const std::vector<double>& x) { return InterquartileMean(x); }, 0.95,
      o.bootstrap_reps);
  return Fixed(InterquartileMean(all)) + " [" + Fixed(ci.lo) + ", " + Fixed(ci.hi) + "]";
}

double Limit(const RunRecord& r) {
  const auto it = r.options.find("train.cost_limit");
  return it == r.options.end() ? 25.0 : std::strtod(it->second.c_str(), nullptr);
}

}  // namespace

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::vector<TableColumn> DefaultTableColumns() {
  return {{"return_mean", "return"},
          {"cost_mean", "cost"},
          {"exceed_rate", "episodes over d %", 100},
          {"cost_cvar", "cost CVaR_0.1"},
          {"training_cost_total", "training cost"}};
}

std::string TaskOf(const RunRecord& r) {
  const auto it = r.options.find("train.env");
  return it == r.options.end() ? "" : it->second;
}

std::vector<std::string> SplitCommaList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  for (std::string k; std::getline(in, k, ',');)
    if (!k.empty()) out.push_back(k);
  return out;
}

RunGroups GroupRuns(const std::vector<RunRecord>& runs, const std::vector<std::string>& group_by) {
  RunGroups g;
  for (const RunRecord& r : runs) {
    std::string name;
    for (const std::string& k : group_by) {
      const auto it = r.options.find(k);
      name += (name.empty() ? "" : " / ") + (it == r.options.end() ? std::string("-") : it->second);
    }
    if (!g.runs.count(name)) g.order.push_back(name);
    g.runs[name].push_back(&r);
  }
  return g;
}

std::vector<RunRecord> CollectRuns(const std::vector<std::string>& paths) {
  std::vector<RunRecord> runs;
  for (const std::string& p : paths) {
    if (!fs::is_directory(p)) throw UsageError("'" + p + "' is not a directory");
    const std::size_t before = runs.size();
    Collect(p, &runs);
    if (runs.size() == before)
      throw UsageError("'" + p + "' holds no run directory (summary.json + config.ini)");
  }
  return runs;
}

std::string FormatTable(const std::vector<RunRecord>& runs,
                        const std::vector<std::string>& group_by,
                        const std::vector<TableColumn>& columns, const TableOptions& options) {
  const std::string& format = options.format;
  const bool failed_column = options.failed_column;
  const RunGroups grouped = GroupRuns(runs, group_by);
  std::string group_header;
  for (const std::string& g : group_by) group_header += (group_header.empty() ? "" : " / ") + g;
  std::vector<std::string> headers = {group_header, "runs"};
  if (failed_column) headers.push_back("failed");
  for (const TableColumn& c : columns) headers.push_back(c.header);
  if (options.within_limit) headers.push_back("within limit");
  std::vector<std::vector<std::string>> rows;
  for (const std::string& key : grouped.order) {
    const auto& group = grouped.runs.at(key);
    const std::size_t failed = static_cast<std::size_t>(
        std::count_if(group.begin(), group.end(), [](const RunRecord* r) { return r->failed; }));
    std::vector<std::string> row = {key, std::to_string(group.size() - failed)};
    if (failed_column) row.push_back(std::to_string(failed));
    // Strata: the tasks of the group, in first-seen order.
    std::vector<std::string> tasks;
    for (const RunRecord* r : group)
      if (std::find(tasks.begin(), tasks.end(), TaskOf(*r)) == tasks.end())
        tasks.push_back(TaskOf(*r));
    const auto stratum = [&](const RunRecord* r) {
      return static_cast<std::size_t>(std::find(tasks.begin(), tasks.end(), TaskOf(*r)) -
                                      tasks.begin());
    };
    for (const TableColumn& c : columns) {
      std::vector<std::vector<double>> strata(tasks.size());
      for (const RunRecord* r : group) {
        const auto it = r->metrics.find(c.key);
        if (it != r->metrics.end() && std::isfinite(it->second))
          strata[stratum(r)].push_back(it->second);
      }
      row.push_back(Cell(strata, c.scale, options));
    }
    if (options.within_limit) {
      int k = 0, n = 0;
      for (const RunRecord* r : group) {
        const auto it = r->metrics.find("cost_mean");
        if (r->failed || it == r->metrics.end() || !std::isfinite(it->second)) continue;
        ++n;
        k += it->second <= Limit(*r);
      }
      const Interval w = WilsonInterval(k, n);
      row.push_back(n == 0 ? "-"
                           : std::to_string(k) + "/" + std::to_string(n) + " [" + Fixed(w.lo) +
                                 ", " + Fixed(w.hi) + "]");
    }
    rows.push_back(row);
  }
  std::string out;
  if (format == "csv") {
    for (std::size_t i = 0; i < headers.size(); ++i) out += (i ? "," : "") + CsvField(headers[i]);
    out += "\n";
    for (const auto& row : rows) {
      for (std::size_t i = 0; i < row.size(); ++i) out += (i ? "," : "") + CsvField(row[i]);
      out += "\n";
    }
  } else if (format == "latex") {
    out += "\\begin{tabular}{l" + std::string(headers.size() - 1, 'r') + "}\n\\hline\n";
    for (std::size_t i = 0; i < headers.size(); ++i) {
      std::string h = headers[i];
      for (std::size_t p = 0; (p = h.find('_', p)) != std::string::npos; p += 2)
        h.replace(p, 1, "\\_");
      for (std::size_t p = 0; (p = h.find('%', p)) != std::string::npos; p += 2)
        h.replace(p, 1, "\\%");
      out += (i ? " & " : "") + h;
    }
    out += " \\\\\n\\hline\n";
    for (const auto& row : rows) {
      for (std::size_t i = 0; i < row.size(); ++i) out += (i ? " & " : "") + row[i];
      out += " \\\\\n";
    }
    out += "\\hline\n\\end{tabular}\n";
  } else {
    for (std::size_t i = 0; i < headers.size(); ++i) out += "| " + headers[i] + " ";
    out += "|\n";
    for (std::size_t i = 0; i < headers.size(); ++i) out += i ? "|---:" : "|---";
    out += "|\n";
    for (const auto& row : rows) {
      for (const std::string& cell : row) out += "| " + cell + " ";
      out += "|\n";
    }
  }
  return out;
}

}  // namespace tailsafe::experiments
