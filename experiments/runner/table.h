// `tailsafe table`: results tables from run directories, one row per group of runs (seeds), with
// the statistics of experiments/runner/stats.h: by default the interquartile mean and its 95%
// stratified-bootstrap interval (strata: the tasks in the group), and the seeds whose mean
// evaluation cost meets their limit with a Wilson interval; mean +- std (sample std) or the
// per-seed values on request.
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

// The run's task (train.env; "" when absent): the stratum of the bootstrap intervals.
std::string TaskOf(const RunRecord& r);

// Runs by group: the values of the group_by option keys joined by " / " ("-" for a key a run
// does not set), groups in first-seen order.
struct RunGroups {
  std::vector<std::string> order;
  std::map<std::string, std::vector<const RunRecord*>> runs;
};
RunGroups GroupRuns(const std::vector<RunRecord>& runs, const std::vector<std::string>& group_by);

// "a,b,,c" -> {a, b, c}: the comma-separated lists of the commands' options.
std::vector<std::string> SplitCommaList(const std::string& text);

// Every run directory at or below each path (a directory holding summary.json and config.ini).
// Throws UsageError for a path that does not exist or holds no run.
std::vector<RunRecord> CollectRuns(const std::vector<std::string>& paths);

struct TableColumn {
  std::string key;     // metric key
  std::string header;  // column title
  double scale = 1;    // e.g. 100 for percentages
};

// The columns of `tailsafe table` and of a sweep's results: return, cost, episodes over the
// limit %, cost CVaR, training cost.
std::vector<TableColumn> DefaultTableColumns();

struct TableOptions {
  std::string format = "md";   // md, csv or latex
  std::string stat = "iqm";    // iqm: IQM [95% interval]; mean: mean +- std; seeds: every value
  bool failed_column = false;  // a "failed" column counting the failed records
  bool within_limit = true;    // a "within limit" column: k/n seeds [Wilson 95%]
  int bootstrap_reps = 20000;
};

// Groups by the given option keys (first-seen order; "runs" counts the finished ones).
std::string FormatTable(const std::vector<RunRecord>& runs,
                        const std::vector<std::string>& group_by,
                        const std::vector<TableColumn>& columns, const TableOptions& options);

// A CSV field, quoted when it holds a comma, a quote or a newline (RFC 4180).
std::string CsvField(const std::string& s);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_TABLE_H_
