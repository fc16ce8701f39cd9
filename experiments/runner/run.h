// The application layer as a library: train a run directory, evaluate one, evaluate a baseline
// policy. `tailsafe train` and `tailsafe eval` are thin front ends over these calls (argv in,
// a printed summary out); sweeps start them as child processes.
//
// A run directory <out>/<env>__<algo>__s<seed>__<UTC>/ holds config.ini (the resolved options,
// written first), progress.csv / progress.jsonl (one row per epoch), checkpoint.bin, and when
// training ends summary.json (its metadata and the final evaluation) or, when it diverged,
// failure.json (the epoch and the quantity) instead. `eval` adds eval.json.
//
// Resumable runs: with train.checkpoint_every = N > 0 the whole training state
// (Algorithm::SaveState) goes to state.bin, atomically, at the end of the first epoch past each
// multiple of N env steps; TrainRequest::resume continues a run killed at any point from there,
// with the progress files cut back to that epoch, and ends with the same numbers as the
// uninterrupted run (timing fields aside). state.bin is removed when the run finishes. With a
// training shield, state.bin also holds the shields' counters; the shields themselves keep no
// state between steps and are rebuilt from the options. With eval.every = M > 0, the policy alone
// (no shield) is evaluated on eval.every_episodes episodes of the evaluation stream at the end of
// the first epoch past each multiple of M steps, in columns eval_return_mean and eval_cost_mean
// of progress.csv (NaN in the other rows); this reads the policy only and changes no result.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_RUN_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_RUN_H_

#include <filesystem>
#include <optional>
#include <string>

#include "algos/algorithm.h"
#include "algos/distributional.h"
#include "algos/evaluate.h"
#include "experiments/runner/config.h"
#include "shields/shield.h"

namespace tailsafe::experiments {

// The run-level keys: the master seed, the budget, periodic checkpoints and evaluations.
struct RunKeys {
  long long seed = 1, steps = 200000, checkpoint_every = 0, eval_every = 0;
  int eval_every_episodes = 10;
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("train.seed", seed, "master seed; every RNG stream is split from it");
    v("train.steps", steps, "env steps of training (whole epochs)");
    v("train.checkpoint_every", checkpoint_every,
      "env steps between state snapshots for train --resume (0: none)");
    v("eval.every", eval_every, "env steps between periodic evaluations in progress.csv (0: none)");
    v("eval.every_episodes", eval_every_episodes, "episodes of each periodic evaluation");
  }
};

struct TrainRequest {
  Config config;             // train.env, train.algo, train.seed, train.steps and every option
  std::string out = "runs";  // parent folder of the run directory
  std::string run_dir;       // exact run directory instead (sweeps); must not hold a finished run
  bool quiet = false;        // no progress line on stderr
  // Continue the run in this directory from its last periodic checkpoint (state.bin); config
  // must then be empty (the run's config.ini is used).
  std::string resume;
};

// A shield's statistics over training and over the final evaluation.
struct ShieldReport {
  std::string name;
  shields::ShieldStats train, eval;
};

struct RunResult {
  std::filesystem::path dir;
  std::string env, algo;
  long long seed = 0;
  double cost_limit = 0;
  algos::TrainSummary summary;
  algos::EvalOptions eval_options;
  algos::EvalMetrics metrics;                           // the final evaluation (summary.json)
  std::optional<algos::ChanceConstraintReport> chance;  // dppo-lag on a one-cost task
  std::optional<ShieldReport> shield;
};

// Trains one run and evaluates its final policy. Throws UsageError for bad options (before the
// run directory exists) and RunDiverged when training diverged (the directory then holds
// failure.json, no summary.json).
RunResult RunTraining(const TrainRequest& request);

struct EvalResult {
  std::filesystem::path written;  // eval.json, or empty (baseline without --out)
  std::string title;
  algos::EvalOptions options;
  algos::EvalMetrics metrics;
  std::optional<algos::ChanceConstraintReport> chance;
  std::optional<std::pair<std::string, shields::ShieldStats>> shield;  // name, statistics
};

// Evaluates the checkpoint of a run directory with the run's own options; `overrides` holds
// eval.* keys, train.cost_limit and shield.name given on the command line. With seed, the
// evaluation stream is split from it instead of from the run's master seed. Writes eval.json.
EvalResult EvaluateRun(const std::filesystem::path& dir, const Config& overrides,
                       std::optional<long long> seed);

// Evaluates a uniformly random or all-zero policy on a task (config: train.env, env.*, eval.*,
// shield.*); writes eval.json into out when it is not empty.
EvalResult EvaluateBaseline(Config config, const std::string& policy, long long seed,
                            const std::filesystem::path& out);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_RUN_H_
