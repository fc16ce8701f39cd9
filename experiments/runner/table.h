// `tailsafe table`: results tables (mean +- std over seeds per group) from run directories.
#ifndef TAILSAFE_EXPERIMENTS_TABLE_H_
#define TAILSAFE_EXPERIMENTS_TABLE_H_

#include <map>
#include <string>
#include <vector>

namespace tailsafe::experiments {

// One finished run: its resolved options and its metrics (eval.json when present, else the
// final evaluation in summary.json, plus summary.json's training fields).
struct RunRecord {
  std::string dir;
  std::map<std::string, std::string> options;  // config.ini keys
  std::map<std::string, double> metrics;
  bool failed = false;  // a sweep job that did not finish: counted, no metrics
};

// Every run directory at or below each path (a directory holding summary.json and config.ini).
// Throws UsageError for a path that does not exist or holds no run.
std::vector<RunRecord> CollectRuns(const std::vector<std::string>& paths);

struct TableColumn {
  std::string key;     // metric key
  std::string header;  // column title
  double scale = 1;    // e.g. 100 for percentages
};

// The columns of `tailsafe table` and of a sweep's results: return, cost, violation rate %,
// cost CVaR, training cost.
std::vector<TableColumn> DefaultTableColumns();

// Groups by the given option keys and formats mean +- std over the runs of each group ("runs"
// counts the finished ones; with failed_column, a "failed" column counts the failed records).
std::string FormatTable(const std::vector<RunRecord>& runs,
                        const std::vector<std::string>& group_by,
                        const std::vector<TableColumn>& columns, const std::string& format,
                        bool failed_column = false);

// A CSV field, quoted when it holds a comma, a quote or a newline (RFC 4180).
std::string CsvField(const std::string& s);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_TABLE_H_
