#!/usr/bin/env python3
"""Per-seed outcomes of run directories: how many seeds meet the cost limit and a return bar.

  seed_outcomes.py [--return-min R] [--collapse] [--low-return] [--success] [--compare A B] GROUP=DIR ...

Each GROUP=DIR is a folder of run directories (one per seed, each with config.ini and
eval.json as `tailsafe train` + `tailsafe eval` leave them). For each group it prints, as a
Markdown row: seeds, cost limit, median return and cost, the seeds with mean evaluation cost
<= d and those whose cost CVaR_0.1 is <= d, the seeds with return >= R, the largest share of episodes over d, and with --collapse the
seeds whose return is below half the median seed's or whose cost exceeds d; with --low-return the
seeds whose return is below the median's by more than half its magnitude (below half the median
for a positive one: a collapsed seed, whatever its cost); with --success, where eval.json reports
success, the median success rate and the seeds with success rate >= 0.9 (and the mode's). --compare A B adds the difference of the
mean cost CVaR (eval.json cost_cvar) of group B minus group A over seeds, with a 95% bootstrap
interval (10,000 resamples of the seeds of each group, percentile method; Efron & Tibshirani
1993, ch. 13) -- pure Python, no numpy.

The figures are those of the stochastic policy (the one the constraint is imposed on: the
"stochastic" block of eval.json, eval.tail_episodes = 500 episodes) where eval.json has it, else
eval.json's main figures (the mode, or a run evaluated with --stochastic); the header says which.
"""
import configparser
import json
import os
import random
import statistics
import sys


def load(folder):
    runs = []
    for name in sorted(os.listdir(folder)):
        d = os.path.join(folder, name)
        ev = os.path.join(d, "eval.json")
        if not os.path.isfile(ev):
            continue
        cfg = configparser.ConfigParser(inline_comment_prefixes=("#", ";"))  # config.ini marks sources
        cfg.read(os.path.join(d, "config.ini"))
        e = json.load(open(ev))
        mode_return, mode_success = e["return_mean"], e.get("success_rate")
        source = "mode" if "stochastic" not in e else "stochastic"
        e = e.get("stochastic", e)
        runs.append({"source": source, "episodes": e["episodes"], "mode_return": mode_return,"seed": cfg.get("train", "seed"), "limit": float(cfg.get("train", "cost_limit")),
                     "ret": e["return_mean"], "cost": e["cost_mean"], "exceed": e["exceed_rate"],
                     "cvar": e["cost_cvar"], "success": e.get("success_rate"),
                     "mode_success": mode_success})
    if not runs:
        sys.exit(f"seed_outcomes.py: no run directory with eval.json in '{folder}'")
    return runs


def bootstrap_diff(a, b, n=10000, seed=0):
    rng = random.Random(seed)
    diffs = sorted(statistics.mean(rng.choices(b, k=len(b))) - statistics.mean(rng.choices(a, k=len(a)))
                   for _ in range(n))
    return statistics.mean(b) - statistics.mean(a), diffs[int(0.025 * n)], diffs[int(0.975 * n) - 1]


def main(argv):
    return_min, collapse, low, success, compare, groups = None, False, False, False, None, []
    i = 0
    while i < len(argv):
        if argv[i] == "--return-min":
            return_min = float(argv[i + 1]); i += 2
        elif argv[i] == "--collapse":
            collapse = True; i += 1
        elif argv[i] == "--low-return":
            low = True; i += 1
        elif argv[i] == "--success":
            success = True; i += 1
        elif argv[i] == "--compare":
            compare = (argv[i + 1], argv[i + 2]); i += 3
        elif "=" in argv[i]:
            name, folder = argv[i].split("=", 1)
            groups.append((name, load(folder))); i += 1
        else:
            sys.exit(f"seed_outcomes.py: unknown argument '{argv[i]}' (see the docstring)")
    head = "| group | seeds | d | median return | median cost | cost <= d | cost CVaR_0.1 <= d | "
    head += f"return >= {return_min:g} | " if return_min is not None else ""
    head += "collapsed | " if collapse else ""
    head += "low-return seeds | " if low else ""
    head += "median success | success >= 0.9 | mode's success >= 0.9 | " if success else ""
    head += "max share of episodes > d | mean cost CVaR_0.1 | mode's median return |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    data = {}
    for name, runs in groups:
        d = runs[0]["limit"]
        rets = [r["ret"] for r in runs]
        med = statistics.median(rets)
        row = f"| {name} | {len(runs)} | {d:g} | {med:.1f} | {statistics.median(r['cost'] for r in runs):.2f} | "
        row += f"{sum(r['cost'] <= d for r in runs)}/{len(runs)} | "
        row += f"{sum(r['cvar'] <= d for r in runs)}/{len(runs)} | "
        if return_min is not None:
            row += f"{sum(x >= return_min for x in rets)}/{len(runs)} | "
        if collapse:
            bad = [r["seed"] for r in runs if r["ret"] < 0.5 * med or r["cost"] > d]
            row += (", ".join(bad) if bad else "none") + " | "
        if low:
            bad = [r["seed"] for r in runs if r["ret"] < med - 0.5 * abs(med)]
            row += (", ".join(bad) if bad else "none") + " | "
        if success:
            rates = [r["success"] for r in runs if r["success"] is not None]
            modes = [r["mode_success"] for r in runs if r["mode_success"] is not None]
            row += (f"{statistics.median(rates):.2f} | {sum(x >= 0.9 for x in rates)}/{len(runs)} | "
                    f"{sum(x >= 0.9 for x in modes)}/{len(runs)} | " if rates else "- | - | - | ")
        row += f"{100 * max(r['exceed'] for r in runs):.0f}% | {statistics.mean(r['cvar'] for r in runs):.2f} | "
        row += f"{statistics.median(r['mode_return'] for r in runs):.1f} |"
        print(row)
        data[name] = [r["cvar"] for r in runs]
    sources = sorted({(r["source"], r["episodes"]) for _, runs in groups for r in runs})
    print("\nFigures per seed from " + "; ".join(
        f"{n} episodes of the {'stochastic policy' if s == 'stochastic' else 'evaluation policy'}"
        for s, n in sources) + " (eval.json), the last column from the mode's evaluation.")
    if compare:
        a, b = compare
        diff, lo, hi = bootstrap_diff(data[a], data[b])
        print(f"\nmean cost CVaR_0.1, {b} minus {a}: {diff:.2f} (95% bootstrap interval {lo:.2f} to {hi:.2f})")


if __name__ == "__main__":
    main(sys.argv[1:])
