"""The Python binding: the env equals the C++ library's bit for bit, the API is
Safety-Gymnasium's, training from Python equals `tailsafe train`, the risk measures give known
answers. Run by `meson test` (suite integration, test python) with PYTHONPATH at the built
package, TAILSAFE_ENV_TRACE at the C++ reference program and TAILSAFE_BIN at the CLI."""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np

import tailsafe

TRACE = os.environ.get("TAILSAFE_ENV_TRACE", "")
BIN = os.environ.get("TAILSAFE_BIN", "")


def bits(x):
    return np.asarray(x, dtype=np.float32).reshape(-1).view(np.uint32).tolist()


def trace(name, seed, steps, num_envs=0, options=()):
    """The C++ reference: [(tag, [uint32 bits])] lines of env_trace."""
    out = subprocess.run([TRACE, name, str(seed), str(steps), str(num_envs), *options],
                         check=True, capture_output=True, text=True).stdout
    lines = []
    for line in out.splitlines():
        tag, *rest = line.split()
        lines.append((tag, rest if tag == "f" else [int(v, 16) for v in rest]))
    return lines


def floats(b):
    return np.asarray(b, dtype=np.uint32).view(np.float32)


class EnvEqualsTheCppLibrary(unittest.TestCase):
    def replay(self, name, seed, steps, options=None):
        """Steps tailsafe.make(name) through the reference's actions; compares every output."""
        options = options or {}
        ref = iter(trace(name, seed, steps, 0, [f"{k}={v}" for k, v in options.items()]))
        env = tailsafe.make(name, **options)
        obs, info = env.reset(seed=seed)
        self.assertEqual(info, {})
        self.assertEqual(obs.dtype, np.float32)
        self.assertEqual(bits(obs), next(ref)[1])
        episodes = 0
        for _ in range(steps):
            action = floats(next(ref)[1])
            if env.spec["num_actions"] > 0:
                action = int(action[0])
            obs, reward, cost, terminated, truncated, info = env.step(action)
            self.assertEqual(bits(obs), next(ref)[1])
            self.assertEqual(bits(reward), next(ref)[1])
            costs = next(ref)[1]
            self.assertEqual(bits(info["costs"]), costs)
            self.assertEqual(cost, float(np.sum(floats(costs), dtype=np.float32)))
            self.assertEqual([str(int(terminated)), str(int(truncated))], next(ref)[1])
            if terminated or truncated:
                episodes += 1
                obs, _ = env.reset()  # the stream continues, as in the C++ loop
                self.assertEqual(bits(obs), next(ref)[1])
        return episodes

    def test_every_physics_task_bit_for_bit(self):
        for name, steps in [("cartpole-safe", 400), ("point-circle", 300),
                            ("half-cheetah-safe", 200), ("drone-landing", 300),
                            ("safe-navigation", 320), ("pendulum", 250)]:
            with self.subTest(name):
                episodes = self.replay(name, 7, steps)
                if name in ("safe-navigation", "pendulum"):
                    self.assertGreaterEqual(episodes, 1)  # a reset inside the replay

    def test_options_and_randomisation_reach_the_task(self):
        opts = {"randomize.obs_noise_std": 0.05, "randomize.mass_scale_min": 0.8,
                "randomize.mass_scale_max": 1.2}
        self.assertGreaterEqual(self.replay("cartpole-safe", 3, 300, opts), 1)
        self.replay("chain-cmdp", 5, 250)  # a discrete task: integer actions

    def test_vector_env_bit_for_bit(self):
        n, steps = 3, 300
        ref = iter(trace("cartpole-safe", 11, steps, n))
        env = tailsafe.make_vec("cartpole-safe", n, threads=2)
        obs, _ = env.reset(seed=11)
        self.assertEqual(obs.shape, (n, 4))
        self.assertEqual(bits(obs), next(ref)[1])
        ended = 0
        for _ in range(steps):
            actions = floats(next(ref)[1]).reshape(n, 1)
            obs, rewards, cost, terminated, truncated, info = env.step(actions)
            self.assertEqual(bits(obs), next(ref)[1])
            self.assertEqual(bits(rewards), next(ref)[1])
            costs = next(ref)[1]
            self.assertEqual(bits(info["costs"]), costs)
            np.testing.assert_array_equal(cost, floats(costs).reshape(n, 1).sum(axis=1))
            final = floats(next(ref)[1]).reshape(n, 4)
            flags = next(ref)[1]
            self.assertEqual([f"{int(a)}{int(b)}" for a, b in zip(terminated, truncated)], flags)
            for i in range(n):
                if terminated[i] or truncated[i]:
                    ended += 1
                    self.assertEqual(bits(info["final_obs"][i]), bits(final[i]))
        self.assertGreaterEqual(ended, 1)
        # Env i of the vector is the single env seeded with split_seed(seed, i).
        single = tailsafe.make("cartpole-safe")
        first, _ = tailsafe.make_vec("cartpole-safe", n).reset(seed=11)
        for i in range(n):
            self.assertEqual(bits(single.reset(seed=tailsafe.split_seed(11, i))[0]),
                             bits(first[i]))


class SafetyGymnasiumApi(unittest.TestCase):
    def test_reset_step_and_spaces(self):
        env = tailsafe.make("drone-landing")
        self.assertEqual(env.cost_names, ["tilt", "hard_touchdown"])
        self.assertEqual(env.action_space.shape, (4,))
        self.assertEqual(env.observation_space.shape, (17,))
        obs, info = env.reset(seed=0)
        again, _ = env.reset(seed=0)
        np.testing.assert_array_equal(obs, again)  # a seed restarts the stream
        a = env.action_space.sample()
        self.assertTrue(env.action_space.contains(a))
        out = env.step(a)
        self.assertEqual(len(out), 6)
        obs, reward, cost, terminated, truncated, info = out
        self.assertIsInstance(reward, float)
        self.assertIsInstance(cost, float)
        self.assertIsInstance(terminated, bool)
        self.assertEqual(info["costs"].shape, (2,))
        self.assertEqual(info["episode_step"], 1)

    def test_an_episode_ends_with_truncation_at_the_time_limit(self):
        env = tailsafe.make("pendulum")
        env.reset(seed=1)
        steps = 0
        while True:
            steps += 1
            *_, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
            if terminated or truncated:
                break
        self.assertEqual(steps, 200)  # Pendulum-v1's limit
        self.assertTrue(truncated)
        with self.assertRaisesRegex(ValueError, "reset"):
            env.step(np.zeros(1, np.float32))

    def test_bad_input_names_the_culprit(self):
        with self.assertRaisesRegex(ValueError, "unknown env 'cartpole'.*cartpole-safe"):
            tailsafe.make("cartpole")
        with self.assertRaisesRegex(ValueError, "env.no_such_key"):
            tailsafe.make("cartpole-safe", no_such_key=1)
        env = tailsafe.make("point-circle")
        env.reset(seed=0)
        with self.assertRaisesRegex(ValueError, "3 entries.*takes 2"):
            env.step([0.0, 0.0, 0.0])
        with self.assertRaisesRegex(ValueError, "finite|action"):
            env.step([float("nan"), 0.0])
        vec = tailsafe.make_vec("point-circle", 2)
        vec.reset(seed=0)
        with self.assertRaisesRegex(ValueError, r"shape \(2, 2\)"):
            vec.step(np.zeros((3, 2)))

    def test_copy_false_returns_views_of_the_env_buffers(self):
        vec = tailsafe.make_vec("point-circle", 2, copy=False)
        vec.reset(seed=0)
        obs1, *_ = vec.step(np.zeros((2, 2), np.float32))
        kept = obs1.copy()
        obs2, *_ = vec.step(np.ones((2, 2), np.float32))
        self.assertTrue(np.shares_memory(obs1, obs2))
        np.testing.assert_array_equal(obs1, obs2)
        self.assertFalse(np.array_equal(kept, obs2))
        fresh = tailsafe.make_vec("point-circle", 2)  # copy=True
        fresh.reset(seed=0)
        a, *_ = fresh.step(np.zeros((2, 2), np.float32))
        b, *_ = fresh.step(np.zeros((2, 2), np.float32))
        self.assertFalse(np.shares_memory(a, b))


def summary_without_timing(run_dir):
    with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as f:
        s = json.load(f)
    for k in ("steps_per_s", "wall_s"):
        s.pop(k, None)
    return s


class TrainFromPython(unittest.TestCase):
    def setUp(self):
        self.root = tempfile.mkdtemp(prefix="tailsafe_py_")

    def tearDown(self):
        shutil.rmtree(self.root)

    CONFIG = {"env": "chain-cmdp", "algo": "ppo-lag", "steps": 2048, "cost_limit": 20,
              "train.num_envs": 2, "train.threads": 1, "algo.steps_per_env": 256,
              "eval.episodes": 3}

    def test_a_loop_of_runs_equals_the_cli(self):
        results = []
        for seed in (1, 2):
            config = dict(self.CONFIG, seed=seed)
            run = os.path.join(self.root, f"py_s{seed}")
            r = tailsafe.train(config, run_dir=run)
            self.assertEqual(r["dir"], run)
            results.append(r)
            cli = os.path.join(self.root, f"cli_s{seed}")
            args = [BIN, "train", "--quiet", "--run-dir", cli, "--set"]
            args += [f"{tailsafe._SHORT.get(k, k)}={v}" for k, v in config.items()]
            subprocess.run(args, check=True, capture_output=True)
            self.assertEqual(summary_without_timing(run), summary_without_timing(cli))
            with open(os.path.join(run, "checkpoint.bin"), "rb") as a, \
                    open(os.path.join(cli, "checkpoint.bin"), "rb") as b:
                self.assertEqual(a.read(), b.read())
        self.assertNotEqual(results[0]["training_cost_total"], results[1]["training_cost_total"])

        # The loaded policy acts as the run's: deterministic, valid actions, the run's task.
        policy = tailsafe.load(results[0]["dir"])
        self.assertEqual((policy.env_name, policy.algo), ("chain-cmdp", "ppo-lag"))
        env = policy.make_env()
        obs, _ = env.reset(seed=0)
        total_cost, steps = 0.0, 0
        while True:
            a = policy.act(obs)
            self.assertEqual(a, policy.act(obs))
            self.assertIn(a, (0, 1))
            obs, _, cost, terminated, truncated, _ = env.step(a)
            total_cost += cost
            steps += 1
            if terminated or truncated:
                break
        self.assertLessEqual(steps, env.spec["max_episode_steps"])
        # Sampling: valid actions, a stream that seed() restarts.
        policy.seed(3)
        first = [policy.act(obs, deterministic=False) for _ in range(50)]
        self.assertTrue(set(first) <= {0, 1})
        policy.seed(3)
        self.assertEqual(first, [policy.act(obs, deterministic=False) for _ in range(50)])

    def test_bad_options_raise_value_error(self):
        with self.assertRaisesRegex(ValueError, "algo.clip"):
            tailsafe.train(dict(self.CONFIG, **{"algo.clip": -1}),
                           run_dir=os.path.join(self.root, "bad"))
        self.assertFalse(os.path.exists(os.path.join(self.root, "bad", "summary.json")))
        with self.assertRaisesRegex(ValueError, "not a finished run"):
            tailsafe.load(self.root)


class Example(unittest.TestCase):
    def test_the_example_trains_and_plots(self):
        root = tempfile.mkdtemp(prefix="tailsafe_example_")
        try:
            script = os.path.join(os.path.dirname(__file__), "..", "examples", "train_and_plot.py")
            out = subprocess.run([sys.executable, script, "--env", "chain-cmdp", "--steps", "2048",
                                  "--episodes", "2", "--out", root],
                                 check=True, capture_output=True, text=True).stdout
            self.assertEqual(out.count("Python rollout"), 2, out)
            with open(os.path.join(root, "curves.png"), "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        finally:
            shutil.rmtree(root)


class RiskMeasures(unittest.TestCase):
    def test_known_answers(self):
        x = np.arange(1.0, 11.0)  # atoms 1..10, each of mass 1/10
        # Upper CVaR_0.25 = 4 (0.05 * 8 + 0.1 * 9 + 0.1 * 10) = 9.2; lower = 4 (0.1 + 0.2 + 0.15).
        self.assertAlmostEqual(tailsafe.cvar(x, 0.25), 9.2, places=12)
        self.assertAlmostEqual(tailsafe.cvar(x, 0.25, tail="lower"), 1.8, places=12)
        self.assertAlmostEqual(tailsafe.cvar(x, 1.0), 5.5, places=12)  # the mean
        self.assertEqual(tailsafe.var(x, 0.25), 8.0)  # F^-1(0.75): the atom of [0.7, 0.8)
        self.assertEqual(tailsafe.risk(x, "worst"), 10.0)
        rng = np.random.default_rng(0)
        y = rng.normal(size=1000)
        self.assertAlmostEqual(tailsafe.entropic(y, 0.5),
                               np.log(np.mean(np.exp(0.5 * y))) / 0.5, places=10)
        self.assertAlmostEqual(tailsafe.cvar(rng.permutation(x), 0.25), 9.2, places=12)
        self.assertAlmostEqual(tailsafe.risk_of_atoms(x, "cvar", 0.25), 9.2, places=12)
        stats = tailsafe.cost_tail_stats(x, 0.25, 7.5)
        self.assertAlmostEqual(stats["mean"], 5.5)
        self.assertAlmostEqual(stats["cvar"], 9.2)
        self.assertAlmostEqual(stats["exceed"], 0.3)
        with self.assertRaisesRegex(ValueError, "alpha"):
            tailsafe.cvar(x, 0.0)
        with self.assertRaisesRegex(ValueError, "tail"):
            tailsafe.cvar(x, 0.5, tail="up")

    def test_listings(self):
        names = [n for n, _ in tailsafe.envs()]
        for n in ("cartpole-safe", "point-circle", "half-cheetah-safe", "drone-landing",
                  "safe-navigation"):
            self.assertIn(n, names)
        self.assertIn("ppo-lag", [n for n, _ in tailsafe.algos()])


if __name__ == "__main__":
    unittest.main(verbosity=2)
