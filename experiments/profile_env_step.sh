#!/usr/bin/env bash
# How much of an env step is ODE's own work, and so the fastest that step could be with the task's
# ODE model as it is: `tailsafe bench --filter env_step/TASK` and env_step_planar/TASK (the
# planar_joints formulation; envs/half_cheetah.h) for cartpole-safe and half-cheetah-safe (one
# thread, core 1, random actions, resets included), three runs for the rate and one
# `perf record` (Debian's linux-perf) for the shares of the samples by library. The dynamic
# loader's samples (process start) are left out of the shares. The ceiling is the rate if every
# sample outside libode were free: rate / ODE share. libode's share includes its collision
# routines (half-cheetah-safe's capsule-floor contacts) and its hinge angles.
# Writes paper/profile_env_step.md, copied into the README.
#   bash experiments/profile_env_step.sh            measure (about 15 s), then copy
#   bash experiments/profile_env_step.sh --tables   copy the stored table only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  command -v perf >/dev/null || { echo "profile_env_step.sh: perf is not installed (linux-perf)" >&2; exit 1; }
  tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
  work=runs/profile_env_step
  rm -rf "$work"
  mkdir -p "$work"
  for case in env_step env_step_planar; do
    for task in cartpole-safe half-cheetah-safe; do
      name=$case-$task
      for run in 1 2 3; do
        taskset -c 1 "$tailsafe" bench --json --filter "$case/$task" >> "$work/$name.jsonl"
      done
      taskset -c 1 perf record -q -o "$work/$name.data" -F 9999 \
        "$tailsafe" bench --filter "$case/$task" > /dev/null 2>&1
      perf report -i "$work/$name.data" --no-children --sort dso --stdio 2>/dev/null |
        grep -E '^ +[0-9.]+%' > "$work/$name.dso.txt"
    done
  done
  python3 - "$work" paper/mujoco_half_cheetah.md > paper/profile_env_step.md <<'PY'
import json, re, statistics, sys
work = sys.argv[1]
# MuJoCo's HalfCheetah on this machine: the median of experiments/mujoco_half_cheetah.sh's table.
mujoco = float(re.search(r"\| MuJoCo .*\| ([0-9,]+) \|", open(sys.argv[2]).read()).group(1)
               .replace(",", ""))
# task, ODE steps per env step (env.substeps at its default), the target of issue 19 [steps/s]
tasks = [("cartpole-safe", 2, 500000.0, ""),
         ("half-cheetah-safe", 5, mujoco, " (MuJoCo here)")]
print("| task (one thread) | joints | env steps/s (3 runs, median) | libode's share | "
      "outside libode | ceiling: rate / libode's share | per ODE step (dWorldStep + collisions) | "
      "target | rate / target |")
print("|---|---|---:|---:|---:|---:|---:|---|---:|")
cases = [(case, joints, *t) for case, joints in (("env_step", "ODE joints (`planar_joints = false`)"),
                                                 ("env_step_planar", "planar_joints"))
         for t in tasks]
for case, joints, task, substeps, target, source in cases:
    name = f"{case}-{task}"
    rate = statistics.median(json.loads(l)["value"] for l in open(f"{work}/{name}.jsonl"))
    shares = {}
    for line in open(f"{work}/{name}.dso.txt"):
        m = re.match(r"\s+([0-9.]+)%\s+(\S+)", line)
        if m:
            shares[m.group(2)] = shares.get(m.group(2), 0.0) + float(m.group(1))
    total = sum(v for k, v in shares.items() if not k.startswith("ld-linux"))
    ode = sum(v for k, v in shares.items() if k.startswith("libode")) / total
    ceiling = rate / ode
    per_ode_us = 1e6 / rate * ode / substeps
    print(f"| {task} | {joints} | {rate:,.0f} | {100 * ode:.1f}% | {100 * (1 - ode):.1f}% | "
          f"{ceiling:,.0f} | {per_ode_us:.2f} us x {substeps} | {target:,.0f}{source} | "
          f"{rate / target:.2f}x |")
PY
fi
bash scripts/readme_block.sh profile_env_step paper/profile_env_step.md
cat paper/profile_env_step.md
