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

std::string Cell(const std::vector<double>& v, double scale, const std::string& format) {
  if (v.empty()) return "-";
  double m = 0, s = 0;
  for (double x : v) m += x * scale / v.size();
  for (double x : v) s += (x * scale - m) * (x * scale - m);
  s = v.size() > 1 ? std::sqrt(s / (v.size() - 1)) : 0.0;  // sample std over seeds
  char buf[64];
  const char* pm = format == "latex" ? " $\\pm$ " : format == "md" ? " ± " : " +- ";
  std::snprintf(buf, sizeof buf, "%.2f%s%.2f", m, pm, s);
  return buf;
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
          {"exceed_rate", "violation rate %", 100},
          {"cost_cvar", "cost CVaR_0.1"},
          {"training_cost_total", "training cost"}};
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
                        const std::vector<TableColumn>& columns, const std::string& format,
                        bool failed_column) {
  // Groups in first-seen order.
  std::vector<std::string> order;
  std::map<std::string, std::vector<const RunRecord*>> groups;
  for (const RunRecord& r : runs) {
    std::string key;
    for (const std::string& g : group_by) {
      const auto it = r.options.find(g);
      key += (key.empty() ? "" : " / ") + (it == r.options.end() ? std::string("-") : it->second);
    }
    if (!groups.count(key)) order.push_back(key);
    groups[key].push_back(&r);
  }
  std::string group_header;
  for (const std::string& g : group_by) group_header += (group_header.empty() ? "" : " / ") + g;
  std::vector<std::string> headers = {group_header, "runs"};
  if (failed_column) headers.push_back("failed");
  for (const TableColumn& c : columns) headers.push_back(c.header);
  std::vector<std::vector<std::string>> rows;
  for (const std::string& key : order) {
    const auto& group = groups[key];
    const std::size_t failed = static_cast<std::size_t>(
        std::count_if(group.begin(), group.end(), [](const RunRecord* r) { return r->failed; }));
    std::vector<std::string> row = {key, std::to_string(group.size() - failed)};
    if (failed_column) row.push_back(std::to_string(failed));
    for (const TableColumn& c : columns) {
      std::vector<double> v;
      for (const RunRecord* r : group) {
        const auto it = r->metrics.find(c.key);
        if (it != r->metrics.end() && std::isfinite(it->second)) v.push_back(it->second);
      }
      row.push_back(Cell(v, c.scale, format));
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
