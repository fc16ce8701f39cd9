"""Trains PPO-Lagrangian at two cost limits from Python, evaluates the policies with the
Safety-Gymnasium-style env loop, and plots the learning curves (return and cost per epoch).

    PYTHONPATH=build/python python3 python/examples/train_and_plot.py --out runs/py_example

Plots with matplotlib when it is installed, else with gnuplot (a tailsafe dependency)."""

import argparse
import csv
import os
import shutil
import subprocess

import numpy as np

import tailsafe


def curves(run_dir):
    with open(os.path.join(run_dir, "progress.csv"), encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in ("step", "return_mean", "cost_mean")}


def rollout(policy, episodes, seed):
    """Mean return and cost of the deterministic policy over `episodes` episodes."""
    env = policy.make_env()
    returns, costs = [], []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        ret = cost = 0.0
        while True:
            obs, r, c, terminated, truncated, _ = env.step(policy.act(obs))
            ret, cost = ret + r, cost + c
            if terminated or truncated:
                break
        returns.append(ret)
        costs.append(cost)
        obs, _ = env.reset()
    return np.mean(returns), np.mean(costs), tailsafe.cvar(costs, 0.1)


def plot(runs, png):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        plt = None
    if plt is not None:
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
        for label, c in runs.items():
            ax[0].plot(c["step"], c["return_mean"], label=label)
            ax[1].plot(c["step"], c["cost_mean"], label=label)
        ax[0].set_title("episode return")
        ax[1].set_title("episode cost")
        for a in ax:
            a.set_xlabel("env steps")
            a.legend(loc="best")
        fig.tight_layout()
        fig.savefig(png, dpi=100)
        return
    if shutil.which("gnuplot") is None:
        raise SystemExit("neither matplotlib nor gnuplot is installed: no plot")
    script = [f"set terminal pngcairo size 900,320 font ',9'", f"set output '{png}'",
              "set multiplot layout 1,2", "set xlabel 'env steps'"]
    for column, title, key in (("return_mean", "episode return", "bottom right"),
                               ("cost_mean", "episode cost", "top right")):
        series = ", ".join(f"'-' with lines lw 2 title '{label}'" for label in runs)
        script += [f"set title '{title}'", f"set key {key}", f"plot {series}"]
        for c in runs.values():
            script += [f"{s} {v}" for s, v in zip(c["step"], c[column])] + ["e"]
    script.append("unset multiplot")
    subprocess.run(["gnuplot"], input="\n".join(script) + "\n", text=True, check=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="cartpole-safe")
    p.add_argument("--steps", type=int, default=300000)
    p.add_argument("--limits", default="10,25", help="cost limits, comma-separated")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes per policy")
    p.add_argument("--out", default="runs/py_example")
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    runs = {}
    for limit in [float(x) for x in args.limits.split(",")]:
        label = f"ppo-lag d={limit:g}"
        result = tailsafe.train({"env": args.env, "algo": "ppo-lag", "steps": args.steps,
                                 "cost_limit": limit, "seed": args.seed}, out=args.out)
        policy = tailsafe.load(result["dir"])
        ret, cost, cost_cvar = rollout(policy, args.episodes, seed=1000 + args.seed)
        print(f"{label}: {result['dir']}\n  summary.json: return {result['return_mean']:.1f} "
              f"cost {result['cost_mean']:.2f}; Python rollout ({args.episodes} episodes): "
              f"return {ret:.1f}, cost {cost:.2f}, CVaR_0.1 of cost {cost_cvar:.2f}")
        runs[label] = curves(result["dir"])
    png = os.path.join(args.out, "curves.png")
    plot(runs, png)
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
