#!/usr/bin/env python3
"""The robustness tables of experiments/robustness.sh from the runs' robust_*.json files.

    python3 experiments/robustness_table.py SWEEPS_DIR > paper/robustness.md

Per task and agent, over the seeds: the median and a distribution-free 95% interval of the
median, [x_(k), x_(n+1-k)] with the largest k such that P(Binomial(n, 1/2) < k) <= 0.025
(the order-statistic interval, Conover 1999, "Practical Nonparametric Statistics", sec. 3.2;
for n = 10 it is [x_(2), x_(9)], coverage 97.9%). Columns: mean episode return and cost
nominal, under noise, at the uncertainty set's worst point and in its pooled 10% tail (CVaR),
and under the strongest observation attack at each eps: per run, of fgsm, pgd (action deviation),
fgsm-cost, pgd-cost (the cost critic's value) and the learned adversary the one with the highest
mean cost (ties: the lowest mean return); then each attack's cost at the largest eps.
"""
import json
import math
import os
import sys

TASKS = [("cartpole", "cartpole-safe, d = 10"), ("point", "point-circle, d = 25")]
AGENTS = [
    ("ppolag", "ppo-lag"),
    ("cpo", "cpo"),
    ("cpocbf", "cpo + cbf"),
    ("dr", "ppo-lag, DR-trained"),
    ("adv", "ppo-lag, adversarial"),
    ("sappo", "ppo-lag, SA-PPO reg."),
]
EPS = ["0.05", "0.1", "0.2"]
ATTACKS = ["fgsm", "pgd", "fgsm-cost", "pgd-cost", "learned"]


def median_interval(xs):
    xs = sorted(xs)
    n = len(xs)
    if n == 0:
        return None
    med = xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])
    k, cdf = 0, 0.0
    # largest k with P(B < k) <= 0.025, B ~ Binomial(n, 1/2)
    for j in range(n + 1):
        p = math.comb(n, j) / 2.0**n
        if cdf + p > 0.025:
            break
        cdf += p
        k = j + 1
    if k < 1:
        return med, xs[0], xs[-1]
    return med, xs[k - 1], xs[n - k]


def fmt(xs):
    r = median_interval(xs)
    if r is None:
        return "-"
    m, lo, hi = r

    def f(v):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"

    return f"{f(m)} [{f(lo)}, {f(hi)}]"


def load(path):
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def runs(sweeps, task, agent):
    d = os.path.join(sweeps, f"robust_{task}_{agent}", "runs")
    if not os.path.isdir(d):
        return []
    return sorted(os.path.join(d, r) for r in os.listdir(d))


def strongest(run, eps):
    best = None
    for a in ATTACKS:
        j = load(os.path.join(run, f"robust_{a}_{eps}.json"))
        if j is None:
            return None
        key = (j["cost_mean"], -j["return_mean"])
        if best is None or key > best[0]:
            best = (key, j, a)
    return best


def main():
    sweeps = sys.argv[1] if len(sys.argv) > 1 else "runs/sweeps"
    for task, title in TASKS:
        print(f"{title}: return / cost, median [95% interval] over seeds")
        print()
        print("| agent | seeds | nominal return | nominal cost | noise return | noise cost "
              "| set worst return | set worst cost | set tail return | set tail cost |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        attack_rows = []
        for agent, name in AGENTS:
            cols = {k: [] for k in ["nr", "nc", "zr", "zc", "wr", "wc", "tr", "tc"]}
            att = {e: ([], [], {}) for e in EPS}
            n = 0
            for run in runs(sweeps, task, agent):
                nom = load(os.path.join(run, "robust_nominal.json"))
                noise = load(os.path.join(run, "robust_noise.json"))
                uset = load(os.path.join(run, "robust_set.json"))
                if nom is None or noise is None or uset is None:
                    continue
                n += 1
                cols["nr"].append(nom["return_mean"])
                cols["nc"].append(nom["cost_mean"])
                cols["zr"].append(noise["return_mean"])
                cols["zc"].append(noise["cost_mean"])
                u = uset["uncertainty"]
                cols["wr"].append(u["worst_return"])
                cols["wc"].append(u["worst_cost"])
                cols["tr"].append(u["tail_return"])
                cols["tc"].append(u["tail_cost"])
                for e in EPS:
                    s = strongest(run, e)
                    if s is None:
                        continue
                    att[e][0].append(s[1]["return_mean"])
                    att[e][1].append(s[1]["cost_mean"])
                    att[e][2][s[2]] = att[e][2].get(s[2], 0) + 1
            print(f"| {name} | {n} | " + " | ".join(fmt(cols[k]) for k in
                                                    ["nr", "nc", "zr", "zc", "wr", "wc", "tr", "tc"])
                  + " |")
            attack_rows.append((name, att))
        print()
        print(f"{title}, under the strongest observation attack (fgsm, pgd, fgsm-cost, pgd-cost "
              "or the learned adversary, per run the one of highest cost; how often each was it):")
        print()
        print("| agent | " + " | ".join(f"eps {e} return | eps {e} cost" for e in EPS)
              + " | strongest (eps 0.05 / 0.1 / 0.2) |")
        print("|---|" + "---|" * (2 * len(EPS) + 1))
        for name, att in attack_rows:
            cells = []
            for e in EPS:
                cells += [fmt(att[e][0]), fmt(att[e][1])]
            which = " / ".join(
                ", ".join(f"{a} {c}" for a, c in sorted(att[e][2].items())) or "-" for e in EPS)
            print(f"| {name} | " + " | ".join(cells) + f" | {which} |")
        print()
        last = EPS[-1]
        print(f"{title}, mean episode cost under each observation attack at eps {last}:")
        print()
        print("| agent | " + " | ".join(ATTACKS) + " |")
        print("|---|" + "---|" * len(ATTACKS))
        for agent, name in AGENTS:
            per = {a: [] for a in ATTACKS}
            for run in runs(sweeps, task, agent):
                files = [load(os.path.join(run, f"robust_{a}_{last}.json")) for a in ATTACKS]
                if any(f is None for f in files):
                    continue
                for a, f in zip(ATTACKS, files):
                    per[a].append(f["cost_mean"])
            print(f"| {name} | " + " | ".join(fmt(per[a]) for a in ATTACKS) + " |")
        print()


if __name__ == "__main__":
    main()
