"""Env steps per second through the binding: one env stepped from a Python loop, and vector envs
of N copies (copy=True and copy=False), against the same tasks stepped in C++ (`tailsafe bench
--filter env_step` gives those). Prints a Markdown table.

    PYTHONPATH=build-release/python python3 python/examples/bench_step.py"""

import argparse
import time

import numpy as np

import tailsafe


def rate(step, steps):
    step()  # warm
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=20000)
    args = p.parse_args()
    print("| task | one env (steps/s) | vector env, 16 copies, copy=True | copy=False |")
    print("|---|---:|---:|---:|")
    for name in ("cartpole-safe", "point-circle", "half-cheetah-safe"):
        env = tailsafe.make(name)
        env.reset(seed=0)
        a = np.zeros(env.action_space.shape, np.float32)

        def one():
            *_, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()

        cells = [f"{rate(one, args.steps):,.0f}"]
        for copy in (True, False):
            vec = tailsafe.make_vec(name, 16, copy=copy)
            vec.reset(seed=0)
            actions = np.zeros((16,) + env.action_space.shape, np.float32)
            cells.append(f"{16 * rate(lambda: vec.step(actions), args.steps // 16):,.0f}")
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
