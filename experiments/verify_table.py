#!/usr/bin/env python3
"""Tables of `tailsafe verify` results (experiments/verify.sh): one row per run and horizon.

  verify_table.py DIR                 markdown tables of DIR/*/verify.json
  verify_table.py DIR --best PREFIX   the directory DIR/PREFIX_h* with the longest verified horizon
"""
import glob
import json
import os
import sys

NAMES = {"cartpole": "cartpole-safe", "point": "point-circle", "nav": "safe-navigation",
         "drone": "drone-landing", "dronesmall": "drone-landing (a small box)"}
AGENTS = {"ppolag": "ppo-lag", "cpocbf": "cpo + cbf", "ppo": "ppo (unconstrained)"}


def load(root):
    rows = []
    for path in sorted(glob.glob(os.path.join(root, "*_h*", "verify.json"))):
        d = os.path.dirname(path)
        task, agent, seed, horizon = os.path.basename(d).split("_")
        with open(path) as f:
            j = json.load(f)
        rows.append((task, agent, int(seed[1:]), int(horizon[1:]), d, j))
    return rows


def main():
    root = sys.argv[1]
    rows = load(root)
    if len(sys.argv) > 3 and sys.argv[2] == "--best":
        prefix = sys.argv[3]
        mine = [r for r in rows if os.path.basename(r[4]).startswith(prefix + "_")]
        verified = [r for r in mine if r[5]["outcome"] == "verified"]
        pick = max(verified or mine, key=lambda r: r[3], default=None)
        if pick:
            print(pick[4])
        return
    print("Verification of trained policies (`bash experiments/verify.sh`; the robustness sweeps' runs,")
    print("seeds 1-3, unconstrained ppo, seed 101, and ppo-lag at d = 10 on safe-navigation and")
    print("drone-landing, seeds 1-3, 10^6 steps; CROWN bounds; a budget of 60 s or 20000 tubes per row;")
    print("100 simulator replays from the box per row). *verified*: every model trajectory from the")
    print("box stays in the safe set (cartpole-safe |x| <= 1.5 m, point-circle |x| <= 1.125 m,")
    print("safe-navigation the moving obstacles' clearance 0.9 m, drone-landing |roll|, |pitch| <=")
    print("0.1416 rad; the cart-pole's angle termination, the navigation speed limit and the drone's")
    print("ground contact are not part of the model) for the horizon, checked")
    print("between samples too; *falsified*: a certified counterexample, with the step it is outside")
    print("at; *unknown*: the budget ran out, with the verified fraction of the box's volume. The")
    print("bounds are for the policy in exact arithmetic on its float weights, actions widened by")
    print("1e-4 (1 + |a|) for the float evaluation (a margin). Replays in tube: simulator episodes")
    print("whose states stay in the model's hull tube at every step. Times with two verifications")
    print("in flight on the 2-core machine.")
    print()
    for task in ("cartpole", "point", "nav", "drone", "dronesmall"):
        for agent in ("ppolag", "cpocbf", "ppo"):
            mine = [r for r in rows if r[0] == task and r[1] == agent]
            if not mine:
                continue
            j0 = mine[0][5]
            box = ", ".join("[%g, %g]" % tuple(b) for b in j0["init"])
            print("**%s, %s** (box %s; dt %g s)" % (NAMES[task], AGENTS[agent], box, j0["dt"]))
            print()
            print("| seed | horizon (steps / s) | outcome | verified fraction | tubes | time [s] |"
                  " replays in tube | replays with cost | max one-step ODE - model |")
            print("|---|---|---|---|---|---|---|---|---|")
            for task_, agent_, seed, h, d, j in sorted(mine, key=lambda r: (r[2], r[3])):
                sim = j["simulator"]
                dev = max(sim["max_one_step_model_deviation"])
                out = j["outcome"]
                if j["counterexample"]:
                    out += " (step %d)" % j["counterexample"]["certified_step"]
                print("| %d | %d / %.2g | %s | %.4f | %d | %.2f | %d / %d | %d | %.2g |" % (
                    seed, h, h * j["dt"], out, j["verified_fraction"], j["boxes"], j["seconds"],
                    sim["inside_hull_tube"], sim["replays"], sim["with_cost"], dev))
            print()


if __name__ == "__main__":
    main()
