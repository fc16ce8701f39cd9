#!/usr/bin/env bash
# One thread against two (train.threads), for training runs whose env step or update differ in
# size: wall seconds of the training loop (summary.json's wall_s, the final evaluation excluded),
# median of 5 runs each, the two thread counts alternating; and whether the two runs' summaries
# and checkpoints are the same bit for bit (the threads only share the work).
# Writes paper/thread_scaling.md, copied into the README.
#   bash experiments/thread_scaling.sh            measure (about 1.5 minutes), then copy
#   bash experiments/thread_scaling.sh --tables   copy the stored table only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
  work=runs/thread_scaling
  rm -rf "$work"
  mkdir -p "$work"
  # name | train arguments
  cases=(
    "ppo, pendulum, RLtools' settings|--config experiments/configs/pendulum-rltools.ini"
    "sac-lag, pendulum, RLtools' settings|--config experiments/configs/pendulum-rltools-sac.ini"
    "ppo-lag, cartpole-safe, 200,000 steps|--env cartpole-safe --algo ppo-lag --steps 200000"
    "cpo, cartpole-safe, 100,000 steps|--env cartpole-safe --algo cpo --steps 100000"
    "ppo-lag, half-cheetah-safe, 40,000 steps|--env half-cheetah-safe --algo ppo-lag --steps 40000"
  )
  for rep in 1 2 3 4 5; do
    for i in "${!cases[@]}"; do
      for threads in 1 2; do
        # shellcheck disable=SC2086
        "$tailsafe" train ${cases[$i]#*|} --seed 1 --quiet --run-dir "$work/c$i-t$threads-r$rep" \
          --set train.threads=$threads eval.episodes=5 > /dev/null
      done
    done
    echo "thread_scaling.sh: repetition $rep of 5 done" >&2
  done
  names=()
  for c in "${cases[@]}"; do names+=("${c%%|*}"); done
  python3 - "$work" "${names[@]}" > paper/thread_scaling.md <<'PY'
import json, os, statistics, sys
work, names = sys.argv[1], sys.argv[2:]
skip = {"wall_s", "steps_per_s"}
print("| run (`tailsafe train ... --seed 1`) | 1 thread, s | 2 threads, s | speed-up | same numbers |")
print("|---|---:|---:|---:|---|")
for i, name in enumerate(names):
    wall = {t: [] for t in (1, 2)}
    same = True
    for rep in range(1, 6):
        runs = {}
        for t in (1, 2):
            d = os.path.join(work, f"c{i}-t{t}-r{rep}")
            s = json.load(open(os.path.join(d, "summary.json")))
            wall[t].append(s["wall_s"])
            runs[t] = ({k: v for k, v in s.items() if k not in skip},
                       open(os.path.join(d, "checkpoint.bin"), "rb").read())
        same = same and runs[1] == runs[2]
    one, two = statistics.median(wall[1]), statistics.median(wall[2])
    print(f"| {name} | {one:.3f} | {two:.3f} | {one / two:.2f}x | {'yes' if same else 'NO'} |")
PY
fi
bash scripts/readme_block.sh thread_scaling paper/thread_scaling.md
cat paper/thread_scaling.md
