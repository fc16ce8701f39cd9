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
#include <map>
#include <optional>
#include <string>

#include "algos/algorithm.h"
#include "algos/attacks.h"
#include "algos/distributional.h"
#include "algos/evaluate.h"
#include "experiments/runner/config.h"
#include "shields/shield.h"

namespace tailsafe::experiments {

// The run-level keys: the master seed, the budget, periodic checkpoints and evaluations.
struct RunKeys {
  long long seed = 1, steps = 200000, checkpoint_every = 0, eval_every = 0;
  int eval_every_episodes = 10;
  // env.budget_observation (auto, true or false) and env.time_observation: read by MakeEnv
  // (registry.h), listed here.
  std::string budget_observation = "auto";
  bool time_observation = false;
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("env.budget_observation", budget_observation,
      "observation + spent cost / d (auto: dppo-lag with a cvar or var constraint)");
    v("env.time_observation", time_observation,
      "observation + time left (T - t) / T, for the policy too (the critics see it anyway)");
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

// An uncertainty set (report eq. 30): a box of task parameters. key is env.KEY: a range pair of
// the domain randomisation (env.randomize.mass_scale fixes env.randomize.mass_scale_min = _max
// at each value) or any numeric env.* key (env.mass, env.randomize.obs_noise_std).
struct UncertainRange {
  std::string key;
  double lo = 0, hi = 0;
};
struct UncertaintySet {
  std::vector<UncertainRange> ranges;
  int grid = 5;     // values per range, evenly spaced from lo to hi (1: the midpoint)
  int samples = 0;  // > 0: that many uniform draws from the box instead of the grid
};
struct UncertaintyPoint {
  std::vector<double> values;  // one per range
  double return_mean = 0, cost_mean = 0, exceed_rate = 0, success_rate = 0;
};
// Every point evaluated on the same episodes' seeds; the worst point's mean return and mean
// cost, and the tails of the pooled episodes: the mean of the lowest tail_alpha fraction of
// returns and of the highest tail_alpha fraction of costs (CVaR, eval.cvar_alpha).
struct UncertaintyReport {
  UncertaintySet set;
  std::vector<UncertaintyPoint> points;
  double worst_return = 0, worst_cost = 0, tail_alpha = 0, tail_return = 0, tail_cost = 0;
};

struct EvalResult {
  std::filesystem::path written;  // eval.json, or empty (baseline without --out)
  std::string title;
  algos::EvalOptions options;
  algos::EvalMetrics metrics;  // with an uncertainty set: of the pooled episodes of all points
  // The stochastic policy's eval.tail_episodes episodes beside the mode's (EvalOptions).
  std::optional<algos::EvalMetrics> stochastic;
  std::optional<algos::ChanceConstraintReport> chance;
  std::optional<std::pair<std::string, shields::ShieldStats>> shield;  // name, statistics
  std::map<std::string, std::string> overrides;                        // the keys given
  std::optional<algos::AttackOptions> attack;
  // The cost attacks' critic: its samples and root-mean-square error on them (cost units).
  long long critic_samples = 0;
  double critic_rmse = 0;
  std::optional<UncertaintyReport> uncertainty;
};

struct EvalRequest {
  std::filesystem::path dir;  // the run directory
  // Keys given on the command line: eval.*, env.* (the task's options and its randomisation:
  // noise, masses), attack.*, train.cost_limit, shield.name, mo.weights.
  Config overrides;
  // The evaluation stream is split from this seed instead of from the run's master seed.
  std::optional<long long> seed;
  UncertaintySet uncertainty;  // no ranges: the task as configured
  std::filesystem::path out;   // the JSON written (empty: eval.json in the run directory)
  bool quiet = false;          // no progress on stderr
};

// Evaluates the checkpoint of a run directory with the run's own options and the overrides,
// under the attack (attack.name) and over the uncertainty set they name. Writes the JSON.
EvalResult EvaluateRun(const EvalRequest& request);

// Evaluates a uniformly random or all-zero policy on a task (config: train.env, env.*, eval.*,
// shield.*); writes eval.json into out when it is not empty.
// A uniform action in the env's action box (an index for discrete tasks).
void UniformAction(const envs::EnvSpec& spec, core::Rng& rng, core::Vector<float>& a);

EvalResult EvaluateBaseline(Config config, const std::string& policy, long long seed,
                            const std::filesystem::path& out);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_RUN_H_
