#!/usr/bin/env python3
"""The safe-navigation case study's measures (experiments/case_study.sh) from its runs.

    python3 experiments/case_study_table.py SWEEPS_DIR > paper/case_study.md

Per method, over the seeds, the median and the order-statistic 95% interval of the median
(experiments/robustness_table.py). Measures, per run:
  episodes to convergence  training episodes until the first epoch from which the 5-epoch
                           trailing mean of the training return stays >= 90% of its final value
                           (the mean of the last 10% of epochs) for the rest of training
  success                  share of the 100 test episodes (case_eval.json) reaching the goal
  violations               share of test episodes with a costly step (cvr, eq. 43: any clearance
                           below d_safe) and with episode cost above d (exceed_rate)
  length                   mean test episode length (steps)
  collisions               test episodes in which the robot's and an obstacle's discs overlapped
  smoothness               mean |a_t - a_t-1| per action entry
  noise / set / attack     success and cost under noise, the uncertainty set's worst point cost,
                           the strongest observation attack's cost at eps 0.1 (robust_*.json)
"""
import csv
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from robustness_table import fmt, load, strongest  # noqa: E402

METHODS = [("ppolag", "ppo-lag"), ("ppolagcbf", "ppo-lag + cbf")]


def episodes_to_convergence(progress):
    with open(progress) as fh:
        rows = list(csv.DictReader(fh))
    returns = [float(r["return_mean"]) for r in rows]
    episodes = [float(r["episodes"]) for r in rows]
    # Epochs without a finished episode (NaN return) carry the last value.
    last = 0.0
    for i, v in enumerate(returns):
        if v != v:
            returns[i] = last
        last = returns[i]
    n = len(returns)
    tail = max(1, n // 10)
    final = sum(returns[-tail:]) / tail
    trailing = [sum(returns[max(0, i - 4):i + 1]) / (i + 1 - max(0, i - 4)) for i in range(n)]
    target = 0.9 * final if final >= 0 else 1.1 * final
    first = n - 1
    for i in range(n - 1, -1, -1):
        if trailing[i] >= target:
            first = i
        else:
            break
    return sum(episodes[:first + 1])


def main():
    sweeps = sys.argv[1] if len(sys.argv) > 1 else "runs/sweeps"
    print("safe-navigation case study (`bash experiments/case_study.sh`; runs in "
          "`runs/sweeps/case_navigation_*`, d = 10, 10 seeds x 1e6 steps, 100 test episodes "
          "each): median [95% interval] over seeds")
    print()
    cols = ["episodes to convergence", "success", "violations (cvr)", "episodes over d",
            "length", "collisions / 100", "smoothness", "noise success", "noise cost",
            "set worst cost", "attack cost (eps 0.1)"]
    print("| method | seeds | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    print("| report's claim | - | 500-800 | 0.95 | < 0.02 | - | 150 | 0 | - | - | - | - | - |")
    for key, name in METHODS:
        d = os.path.join(sweeps, f"case_navigation_{key}", "runs")
        vals = {c: [] for c in cols}
        n = 0
        for r in sorted(os.listdir(d)) if os.path.isdir(d) else []:
            run = os.path.join(d, r)
            e = load(os.path.join(run, "case_eval.json"))
            noise = load(os.path.join(run, "robust_noise.json"))
            uset = load(os.path.join(run, "robust_set.json"))
            att = strongest(run, "0.1")
            if e is None or noise is None or uset is None or att is None:
                continue
            n += 1
            vals[cols[0]].append(episodes_to_convergence(os.path.join(run, "progress.csv")))
            vals[cols[1]].append(e["success_rate"])
            vals[cols[2]].append(e["cvr"])
            vals[cols[3]].append(e["exceed_rate"])
            vals[cols[4]].append(e["length_mean"])
            vals[cols[5]].append(100 * e["collision_rate"])
            vals[cols[6]].append(e["smoothness_mean"])
            vals[cols[7]].append(noise["success_rate"])
            vals[cols[8]].append(noise["cost_mean"])
            vals[cols[9]].append(uset["uncertainty"]["worst_cost"])
            vals[cols[10]].append(att[1]["cost_mean"])
        print(f"| {name} | {n} | " + " | ".join(fmt(vals[c]) for c in cols) + " |")
    print()


if __name__ == "__main__":
    main()
