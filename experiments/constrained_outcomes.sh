#!/usr/bin/env bash
# The constrained learners' outcomes against their limits, per seed (issue 12's checks):
#
#   bash experiments/constrained_outcomes.sh main       the main job (quickstart.ini), seeds 1-5
#   bash experiments/constrained_outcomes.sh cartpole   ppo-lag, ppo-pid, cpo on cartpole-safe,
#                                                       d = 5, 10, 25, 10^6 steps, seeds 1-10
#   bash experiments/constrained_outcomes.sh duals      ppo-lag with each lagrange.method on
#                                                       cartpole-safe, d = 10, seeds 1-5
#   bash experiments/constrained_outcomes.sh point      ppo-lag, ppo-pid, cpo, dppo-lag on
#                                                       point-circle, d = 25, 10^6 steps, seeds 1-10
#                                                       (the task's on-policy settings)
#   bash experiments/constrained_outcomes.sh tail       dppo-lag with a CVaR_0.1 constraint against
#                                                       ppo-lag, d = 25, on cartpole-safe with the
#                                                       bonus on the boundary (the risk sweep's
#                                                       setting: env.target_x = 1.5, 3e5 steps),
#                                                       seeds
#                                                       1-10, with the bootstrap interval of the
#                                                       difference in CVaR_0.1 of episode cost
#   bash experiments/constrained_outcomes.sh offpolicy  sac-lag against wcsac (CVaR_0.1 of the cost
#                                                       critic's law) on point-circle, d = 25,
#                                                       10^6 steps, seeds 1-10, default options
#   bash experiments/constrained_outcomes.sh defaults   ppo, ppo-lag, ppo-pid, cpo, dppo-lag with
#                                                       nothing but --env and --algo (each task's
#                                                       settings, its budget and the default d) on
#                                                       cartpole-safe, point-circle,
#                                                       half-cheetah-safe, drone-landing,
#                                                       safe-navigation and pendulum, seeds 1-10:
#                                                       no collapsed seed, the constrained ones
#                                                       within d (issue 36); TASKS="..." for some
#   add --quick for 20k steps and 2 seeds (checks the pipeline)
#   TAG=_name EXTRA="--set key=value ..." bash experiments/constrained_outcomes.sh PART: the same
#                                                       runs with extra train options, in
#                                                       runs/outcomes/PART_name and
#                                                       paper/outcomes_PART_name.md
#   ALGOS="ppo-lag ppo-pid" ... cartpole, point, tail: only those learners
#   D=5 TAG=_d5 ... tail: another cost limit than 25
#   TAILSAFE=PATH ...: that binary instead of build-release's (a sweep that outlives rebuilds)
#   JOBS=1 ...: one run at a time (default 2, the machine's cores)
#   ARCHIVE=1 ... (the default for offpolicy and defaults, campaigns of many hours): each finished
#                 run's config.ini, summary.json, eval.json and checkpoint.bin are copied to
#                 paper/data/outcomes_PART[_name]/GROUP/RUN as it finishes, and archived runs are
#                 restored into runs/ first, so a campaign longer than a sitting (whose runs/ may
#                 not survive it) continues where its committed runs end
#
# Every run is evaluated (`tailsafe eval`: 20 episodes of the mode and 500 of the stochastic policy,
# eval.tail_episodes) and the per-seed outcomes of the stochastic policy, the one the constraint
# is imposed on (experiments/seed_outcomes.py), go to paper/outcomes_PART.md. Runs go to runs/outcomes/PART/;
# a finished run (one with eval.json) is kept, so delete the folder to rerun from scratch. Two
# runs at a time (the machine's 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."

part=${1:-}
steps=1000000
seeds="1 2 3 4 5 6 7 8 9 10"
suffix=""
if [ "${2:-}" = "--quick" ]; then steps=20000; seeds="1 2"; suffix="_quick"; fi
case "$part" in main|cartpole|duals|point|tail|offpolicy|defaults) ;; *)
  echo "constrained_outcomes.sh: unknown part '$part' (main, cartpole, duals, point, tail, offpolicy or defaults)" >&2
  exit 2 ;;
esac

if [ -n "${TAILSAFE:-}" ]; then
  tailsafe=$(realpath "$TAILSAFE")
else
  bash scripts/setup.sh
  if [ ! -f build-release/build.ninja ]; then
    meson setup build-release --buildtype=release -Dtests=false
  fi
  ninja -C build-release >/dev/null
  tailsafe=$PWD/build-release/experiments/tailsafe
fi
tag=${TAG:-}
extra=${EXTRA:-}
root=runs/outcomes$suffix/$part$tag
mkdir -p "$root" paper
archive_default=0
case "$part" in offpolicy | defaults) [ -z "$suffix" ] && archive_default=1 ;; esac
archive=""; [ "${ARCHIVE:-$archive_default}" = 1 ] && archive=paper/data/outcomes_$part$tag$suffix
if [ -n "$archive" ] && [ -d "$archive" ]; then
  for run in "$archive"/*/*/; do
    group=$(basename "$(dirname "$run")")
    [ -d "$root/$group/$(basename "$run")" ] && continue
    mkdir -p "$root/$group" && cp -r "$run" "$root/$group/"
  done
fi
jobs=$(mktemp)
trap 'rm -f "$jobs"' EXIT

# job OUT_DIR SEED ARGS...: one line of the job list: nothing for a run with eval.json; a run
# stopped after a periodic checkpoint (state.bin, no summary.json) is resumed; a finished run is
# evaluated; anything else is trained from the start. Runs keep a checkpoint every
# CHECKPOINT_EVERY (200000) env steps, so a stopped campaign loses at most that much per run.
checkpoint_every=${CHECKPOINT_EVERY:-200000}
job() {
  local out=$1 seed=$2
  shift 2
  printf '%s\n' "d=\$(ls -d $out/*__s${seed}__* 2>/dev/null | head -n 1); \
if [ -n \"\$d\" ] && [ -f \"\$d/eval.json\" ]; then exit 0; fi; \
if [ -n \"\$d\" ] && [ -f \"\$d/state.bin\" ] && [ ! -f \"\$d/summary.json\" ]; then \
$tailsafe train --resume \"\$d\" --quiet >/dev/null || exit 1; \
elif [ -z \"\$d\" ] || [ ! -f \"\$d/summary.json\" ]; then rm -rf \"\$d\"; \
$tailsafe train --seed $seed --quiet --out $out $* $extra \
--set train.checkpoint_every=$checkpoint_every >/dev/null || exit 1; fi; \
d=\$(ls -d $out/*__s${seed}__* | head -n 1); $tailsafe eval \"\$d\" $eval_args >/dev/null || exit 1; \
if [ -n \"$archive\" ]; then a=$archive/\$(basename $out)/\$(basename \"\$d\"); mkdir -p \"\$a\"; \
cp \"\$d\"/config.ini \"\$d\"/summary.json \"\$d\"/eval.json \"\$d\"/checkpoint.bin \"\$a\"/; fi" >> "$jobs"
}

groups=()
eval_args=""
compare=()
case "$part" in
  main)
    for s in 1 2 3 4 5; do job "$root/ppo-lag" "$s" --config experiments/configs/quickstart.ini --steps "$steps"; done
    groups=("ppo-lag=$root/ppo-lag") ;;
  cartpole)
    for d in 5 10 25; do for a in ${ALGOS:-ppo-lag ppo-pid cpo}; do for s in $seeds; do
      job "$root/$a-d$d" "$s" --env cartpole-safe --algo "$a" --steps "$steps" --cost-limit "$d"
    done; groups+=("$a/d$d=$root/$a-d$d"); done; done ;;
  duals)
    for m in ascent pid augmented optimistic; do for s in 1 2 3 4 5; do
      job "$root/$m" "$s" --env cartpole-safe --algo ppo-lag --steps "$steps" --cost-limit 10 --set lagrange.method=$m
    done; groups+=("$m=$root/$m"); done ;;
  point)
    for a in ${ALGOS:-ppo-lag ppo-pid cpo dppo-lag}; do for s in $seeds; do
      job "$root/$a" "$s" --env point-circle --algo "$a" --steps "$steps" --cost-limit 25
    done; groups+=("$a=$root/$a"); done
    [ -z "${ALGOS:-}" ] && compare=(--compare ppo-lag dppo-lag) ;;
  tail)
    [ "$steps" = 1000000 ] && steps=300000
    for a in ${ALGOS:-ppo-lag dppo-lag}; do for s in $seeds; do
      job "$root/$a" "$s" --env cartpole-safe --algo "$a" --steps "$steps" --cost-limit "${D:-25}" \
        --set env.target_x=1.5
    done; groups+=("$a=$root/$a"); done
    [ -z "${ALGOS:-}" ] && compare=(--compare ppo-lag dppo-lag) ;;
  offpolicy)
    for a in ${ALGOS:-sac-lag wcsac}; do for s in $seeds; do
      job "$root/$a" "$s" --env point-circle --algo "$a" --steps "$steps" --cost-limit 25
    done; groups+=("$a=$root/$a"); done
    [ -z "${ALGOS:-}" ] && compare=(--compare sac-lag wcsac) ;;
  defaults)
    # --quick: the steps only; otherwise each task's train.steps (tailsafe list options --env).
    budget=(); [ -n "$suffix" ] && budget=(--steps "$steps")
    for t in ${TASKS:-cartpole-safe point-circle half-cheetah-safe drone-landing safe-navigation pendulum}; do
      for a in ${ALGOS:-ppo ppo-lag ppo-pid cpo dppo-lag}; do for s in $seeds; do
        job "$root/${t}_$a" "$s" --env "$t" --algo "$a" "${budget[@]}"
      done; groups+=("$t/$a=$root/${t}_$a"); done
    done ;;
esac
echo "constrained_outcomes.sh: $(wc -l < "$jobs") runs in $root" >&2
xargs -P "${JOBS:-2}" -I{} -d '\n' bash -c '{}' < "$jobs"
bar=(); case "$part" in point|tail|offpolicy|defaults) ;; *) bar=(--return-min 480) ;; esac  # balancing earns 500
judge=(--collapse); [ "$part" = defaults ] && judge=(--low-return --success)
python3 experiments/seed_outcomes.py "${bar[@]}" "${judge[@]}" "${compare[@]}" "${groups[@]}" > "paper/outcomes_$part$tag$suffix.md"
cat "paper/outcomes_$part$tag$suffix.md"
