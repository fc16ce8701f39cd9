// `tailsafe sweep SWEEP.ini [--jobs N] [--out DIR] [--mpi]`: a grid of `tailsafe train` runs (the
// Cartesian product of [grid] x seeds), at most N at a time as child processes of this
// executable, resumable, with a results table at the end.
//
// SWEEP.ini (read by Config::LoadIni: `#` / `;` start comments):
//   [sweep]
//   name     = cost-limits      sweep name (default: the file's stem)
//   out      = runs/sweeps/x    sweep directory, relative to the current directory
//                               (default runs/sweeps/<name>; --out overrides)
//   jobs     = 2                runs in flight (default: the online cores; --jobs overrides)
//   seeds    = 1,2,3            master seeds (default 1); every grid point runs each seed
//   steps    = 200000           train.steps of every run (default: base config / train's)
//   episodes = 20               if set, `tailsafe eval RUN --episodes N` after training
//   config   = base.ini         base train config, relative to the sweep file
//   [grid]                      one axis per key: a dotted config key or env, algo,
//   algo       = ppo-lag, cpo   cost_limit, steps (train.*); values split at ',' -- or at '|'
//   cost_limit = 10, 25         when the list holds one (algo.hidden = 64,64 | 32,32)
//   [set]                       fixed overrides for every run (same key names)
//   train.num_envs = 2
// A key may appear in only one of [grid], [set] and `steps`; seeds come from `seeds` only.
//
// Layout of the sweep directory:
//   runs/<point>__s<seed>/   the run directory (`train --run-dir`), point = "key=value__..."
//                            over the grid keys in sorted order (unsafe characters -> '_');
//                            plus log.txt (the children's stdout and stderr) and status.json
//                            (state, failed stage, exit code, last error line, the options),
//                            written atomically when the job ends.
//   failures.csv             the jobs that failed in the last invocation, with the error
//   results.md, results.csv  one row per grid point: finished / failed seeds, mean +- std
//                            over the finished seeds (FormatTable's columns)
// Resumption: a job whose status.json says done with the same options, whose summary.json
// (and eval.json with `episodes`) exists, is skipped; a failed or missing job is rerun from
// scratch (only the eval stage if training had finished). An attempt that was killed (its
// status.json still says running, with the same options) after a periodic checkpoint
// (train.checkpoint_every > 0: state.bin) continues with `train --resume`, which ends with the
// uninterrupted run's numbers. A finished job whose options no
// longer match the sweep file is an error (never a silently mixed table). Exit code 0 if every
// job finished, 1 if some failed (the table still covers the rest), 2 for bad input.
//
// On a cluster (`mpirun -n N tailsafe sweep SWEEP.ini --mpi`, or `srun -n N ...`): rank 0
// coordinates (reads the file, holds the lock, writes status.json as each run ends and the
// tables at the end); ranks 1..N-1 ask it for the next run whenever one of their --jobs slots
// frees and run it exactly as the local runner would. The directory must be on a file system
// every rank sees. A rank that dies ends the whole launch (MPI's default); its runs die with it
// and the same command resumes.
#ifndef TAILSAFE_EXPERIMENTS_SWEEP_H_
#define TAILSAFE_EXPERIMENTS_SWEEP_H_

#include <string>
#include <vector>

namespace tailsafe::experiments {

struct SweepRequest {
  std::string file;  // SWEEP.ini
  int jobs = 0;      // runs in flight; 0: [sweep] jobs, else the online cores
  std::string out;   // sweep directory; empty: [sweep] out, else runs/sweeps/<name>
  // Run under MPI (mpirun / srun): rank 0 hands out the runs, ranks 1..N-1 run them, `jobs` at
  // a time each (default 1; [sweep] jobs is the local runner's).
  bool mpi = false;
};
// Whether this build has the MPI runner (Open MPI found by Meson).
bool SweepHasMpi();
// Runs the sweep with this executable's `train` and `eval` as child processes; progress on
// stderr, the results table on stdout. Returns 0 if every job finished, 1 if some failed;
// throws UsageError for bad input.
int RunSweep(const SweepRequest& request);
// The SWEEP.ini format, for --help.
const char* SweepFileHelp();

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_SWEEP_H_
