#!/usr/bin/env bash
# cartpole-safe's and half-cheetah-safe's two formulations (env.planar_joints: the ODE joints of
# every published result, or the planar rows only; envs/cartpole.h, envs/half_cheetah.h):
#   1. env steps/s, `tailsafe bench --filter env_step/TASK` against env_step_planar/TASK, one
#      thread on core 1, three alternating runs, medians;
#   2. ppo-lag trained on each, 10 seeds x 300,000 steps, one thread per run, two runs at a time
#      (experiments/sweeps/planar_cartpole.ini, planar_cheetah.ini): IQM [95% stratified bootstrap
#      interval] of the evaluation metrics, and the training loop's median env steps/s.
# The motion is the same to rounding (the envs' tests follow both step by step), so the trained
# agents should agree within seed noise: the tables say whether they do.
# Writes paper/planar_joints.md, copied into the README.
#   bash experiments/planar_joints.sh            measure (about 3 minutes on 2 cores), then copy
#   bash experiments/planar_joints.sh --tables   copy the stored table only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
  work=runs/planar_joints
  rm -rf "$work" runs/sweeps/planar_cartpole runs/sweeps/planar_cheetah
  mkdir -p "$work"
  for run in 1 2 3; do
    for task in cartpole-safe half-cheetah-safe; do
      for case in env_step env_step_planar; do
        taskset -c 1 "$tailsafe" bench --json --filter "$case/$task" >> "$work/bench.jsonl"
      done
    done
  done
  for task in cartpole cheetah; do
    "$tailsafe" sweep "experiments/sweeps/planar_$task.ini" > /dev/null ||
      { echo "planar_joints.sh: the planar_$task sweep had failures" >&2; exit 1; }
    "$tailsafe" table "runs/sweeps/planar_$task" --group-by env.planar_joints > "$work/$task.md"
  done
  python3 - "$work" > paper/planar_joints.md <<'PY'
import json, os, statistics, sys
work = sys.argv[1]
bench = {}
for line in open(f"{work}/bench.jsonl"):
    f = json.loads(line)
    bench.setdefault(f["name"], []).append(f["value"])
print("| one thread, env steps/s (3 runs, median) | ODE joints (`planar_joints = false`) | planar_joints | speed-up |")
print("|---|---:|---:|---:|")
for task in ("cartpole-safe", "half-cheetah-safe"):
    a = statistics.median(bench[f"env_step/{task}"])
    b = statistics.median(bench[f"env_step_planar/{task}"])
    print(f"| `tailsafe bench`: {task} | {a:,.0f} | {b:,.0f} | {b / a:.2f}x |")
for task, name in (("cartpole", "cartpole-safe"), ("cheetah", "half-cheetah-safe")):
    runs = f"runs/sweeps/planar_{task}/runs"
    rate = {"false": [], "true": []}
    for d in os.listdir(runs):
        s = json.load(open(f"{runs}/{d}/summary.json"))
        rate[d.split("__")[0].split("=")[1]].append(s["steps_per_s"])
    a, b = statistics.median(rate["false"]), statistics.median(rate["true"])
    print(f"| ppo-lag training on {name} (10 runs, median) | {a:,.0f} | {b:,.0f} | {b / a:.2f}x |")
for task, name in (("cartpole", "cartpole-safe"), ("cheetah", "half-cheetah-safe")):
    print()
    print(f"ppo-lag on {name}, 10 seeds x 300,000 steps, by env.planar_joints "
          f"(`runs/sweeps/planar_{task}`):")
    print()
    print(open(f"{work}/{task}.md").read().rstrip())
PY
fi
bash scripts/readme_block.sh planar_joints paper/planar_joints.md
cat paper/planar_joints.md
