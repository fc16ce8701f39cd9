"""tailsafe from Python: the tasks with Safety-Gymnasium's API, training, trained policies and
risk measures, over the C++ library the `tailsafe` CLI uses (one implementation, bit-equal).

    import tailsafe
    env = tailsafe.make("point-circle")
    obs, info = env.reset(seed=0)
    obs, reward, cost, terminated, truncated, info = env.step(env.action_space.sample())

    result = tailsafe.train({"env": "cartpole-safe", "algo": "ppo-lag", "steps": 100000,
                             "cost_limit": 10})
    policy = tailsafe.load(result["dir"])
    action = policy.act(obs)

Options are the CLI's keys (`tailsafe list options`): "env", "algo", "seed", "steps" and
"cost_limit" stand for train.*; numbers, booleans and lists are written as the CLI reads them.
"""

import json
import os

import numpy as np

from . import _tailsafe

__all__ = ["make", "make_vec", "train", "load", "Box", "Discrete", "Env", "VectorEnv", "Policy",
           "risk", "cvar", "var", "entropic", "risk_of_atoms", "cost_tail_stats", "envs", "algos",
           "split_seed"]

_SHORT = {"env": "train.env", "algo": "train.algo", "seed": "train.seed", "steps": "train.steps",
          "cost_limit": "train.cost_limit"}


def _text(value):
    """A Python value as the CLI writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, np.ndarray)):
        return ",".join(_text(v) for v in value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


class Box:
    """A continuous space (Gymnasium's Box): low, high, shape, dtype, sample(), contains()."""

    def __init__(self, low, high, seed=None):
        self.low = np.asarray(low, dtype=np.float32)
        self.high = np.asarray(high, dtype=np.float32)
        self.shape = self.low.shape
        self.dtype = np.float32
        self._rng = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)

    def sample(self):
        low = np.where(np.isfinite(self.low), self.low, -1.0)
        high = np.where(np.isfinite(self.high), self.high, 1.0)
        return self._rng.uniform(low, high).astype(np.float32)

    def contains(self, x):
        x = np.asarray(x, dtype=np.float32)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.low}, {self.high}, {self.shape}, float32)"


class Discrete:
    """A finite action set {0, ..., n-1} (Gymnasium's Discrete)."""

    def __init__(self, n, seed=None):
        self.n = int(n)
        self.shape = ()
        self.dtype = np.int64
        self._rng = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)

    def sample(self):
        return int(self._rng.integers(self.n))

    def contains(self, x):
        return int(x) == x and 0 <= int(x) < self.n

    def __repr__(self):
        return f"Discrete({self.n})"


def _spaces(spec):
    obs = Box(np.full(spec["obs_dim"], -np.inf, np.float32),
              np.full(spec["obs_dim"], np.inf, np.float32))
    if spec["num_actions"] > 0:
        return obs, Discrete(spec["num_actions"])
    return obs, Box(spec["act_low"], spec["act_high"])


class Env:
    """One task with Safety-Gymnasium's API.

    reset(seed=None) -> (obs, info); step(action) -> (obs, reward, cost, terminated, truncated,
    info). cost is the sum of the task's cost channels (Safety-Gymnasium's total cost);
    info["costs"] holds each channel (spec["cost_names"]). A seed restarts the task's random
    stream as Env::Seed does in C++; reset() without one continues it.
    """

    def __init__(self, name, **options):
        self._env = _tailsafe.Env(name, {k: _text(v) for k, v in options.items()})
        self.spec = self._env.spec
        self.observation_space, self.action_space = _spaces(self.spec)
        self.cost_names = list(self.spec["cost_names"])
        self._needs_reset = True

    def reset(self, seed=None, options=None):
        if options:
            raise ValueError("reset: options are set in make(), not per episode")
        if seed is not None:
            self._env.seed(int(seed))
            self.action_space.seed(int(seed))
        self._needs_reset = False
        return self._env.reset(), {}

    def step(self, action):
        if self._needs_reset:
            raise ValueError("step: call reset() first (the episode ended or never started)")
        if isinstance(self.action_space, Discrete):
            action = np.asarray([action], dtype=np.float32)
        obs, reward, costs, terminated, truncated, success, collision, unstable = \
            self._env.step(action)
        info = {"costs": costs, "episode_step": self._env.episode_step}
        if self.spec["has_success"]:
            info["success"] = success
        if self.spec["has_collisions"]:
            info["collision"] = collision
        if unstable:
            info["unstable"] = True
        self._needs_reset = terminated or truncated
        return obs, float(reward), float(costs.sum()), terminated, truncated, info

    def close(self):
        pass

    def __repr__(self):
        return f"tailsafe.Env({self.spec['name']!r})"


class VectorEnv:
    """num_envs copies stepped together (in `threads` threads where an env step outweighs the
    hand-off to a thread, else on the calling one), auto-reset at episode ends.

    Env i is seeded with split_seed(seed, i), as the training envs are. step(actions of shape
    (num_envs, act_dim)) -> (obs, rewards, costs, terminated, truncated, info) with arrays of
    length num_envs; costs sum the channels, info["costs"] is (num_envs, channels) and
    info["final_obs"] the last observation of the episodes that ended on this step (obs then
    holds the next episode's first). copy=False returns views of the env's own buffers, valid
    until the next step (Gymnasium's `copy` flag).
    """

    def __init__(self, name, num_envs, threads=1, copy=True, **options):
        self._env = _tailsafe.VectorEnv(name, int(num_envs), int(threads), bool(copy),
                                        {k: _text(v) for k, v in options.items()})
        self.spec = self._env.spec
        self.num_envs = self._env.num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.spec)

    def reset(self, seed=None, options=None):
        if options:
            raise ValueError("reset: options are set in make_vec(), not per episode")
        if seed is not None:
            self._env.seed(int(seed))
        return self._env.reset(), {}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float32)
        if isinstance(self.single_action_space, Discrete):
            actions = actions.reshape(self.num_envs, 1)
        obs, rewards, costs, terminated, truncated, final_obs = self._env.step(actions)
        info = {"costs": costs, "final_obs": final_obs}
        return obs, rewards, costs.sum(axis=1), terminated, truncated, info

    def close(self):
        pass


def make(name, **options):
    """The task `name` (tailsafe.envs()) with env.* options: make("point-circle", mass=1.2)."""
    return Env(name, **options)


def make_vec(name, num_envs, threads=1, copy=True, **options):
    """A VectorEnv of num_envs copies of the task."""
    return VectorEnv(name, num_envs, threads=threads, copy=copy, **options)


def train(config, out="runs", run_dir=None, quiet=True):
    """Trains one run as `tailsafe train` does, from a dict of options (keys as in the CLI;
    "env", "algo", "seed", "steps", "cost_limit" for train.*). Writes the run directory (under
    out, or exactly run_dir) and returns its summary.json as a dict with "dir" added.
    Raises ValueError for bad options, RuntimeError if training diverged."""
    options = {_SHORT.get(k, k): _text(v) for k, v in config.items()}
    directory = _tailsafe.train(options, str(out), "" if run_dir is None else str(run_dir),
                                bool(quiet))
    with open(os.path.join(directory, "summary.json"), encoding="utf-8") as f:
        result = json.load(f)
    result["dir"] = directory
    return result


class Policy:
    """A trained policy from a run directory: act(obs) is the deterministic action the CLI's
    evaluation uses; act(obs, deterministic=False) samples the stochastic policy from its
    sampling stream, which seed(s) restarts (seed 0 when loaded)."""

    def __init__(self, run_dir):
        self._policy = _tailsafe.Policy(str(run_dir))
        self.env_name = self._policy.env_name
        self.algo = self._policy.algo
        self.spec = self._policy.spec

    def seed(self, seed):
        self._policy.seed(int(seed))

    def act(self, obs, deterministic=True):
        action = self._policy.act(obs, bool(deterministic))
        if self.spec["num_actions"] > 0:
            return int(action[0])
        return action

    def cost_quantiles(self, obs):
        """The quantile cost critic's atoms at obs (dppo-lag, sac-lag's quantile variants);
        empty for policies without one."""
        return np.asarray(self._policy.cost_quantiles(obs))

    def make_env(self):
        """The run's task with the run's env.* options."""
        return Env(self.env_name, **self._policy.env_options)


def load(run_dir):
    """The policy of a finished run directory (config.ini and checkpoint.bin)."""
    return Policy(run_dir)


def risk(samples, kind="cvar", alpha=0.1, tail="upper", beta=0.0, eta=0.0):
    """A risk measure of equally weighted samples: kind is mean, var, cvar, entropic, wang, cpw,
    power or worst; tail "upper" for costs (CVaR_alpha = mean of the worst alpha fraction of the
    highest values), "lower" for returns."""
    return _tailsafe.risk_of_samples(np.asarray(samples, dtype=np.float64).ravel(), kind,
                                     float(alpha), tail, float(beta), float(eta))


def cvar(samples, alpha, tail="upper"):
    return risk(samples, "cvar", alpha, tail)


def var(samples, alpha, tail="upper"):
    return risk(samples, "var", alpha, tail)


def entropic(samples, beta):
    """(1/beta) log E exp(beta X)."""
    return risk(samples, "entropic", 1.0, "upper", beta)


def risk_of_atoms(atoms, kind="cvar", alpha=0.1, tail="upper", beta=0.0, eta=0.0):
    """A risk measure of N sorted quantile atoms (a quantile critic's output)."""
    return _tailsafe.risk_of_atoms(np.asarray(atoms, dtype=np.float64).ravel(), kind,
                                   float(alpha), tail, float(beta), float(eta))


def cost_tail_stats(costs, alpha, limit):
    """Mean, VaR_alpha, CVaR_alpha (upper tail) and P(C > limit) of episode costs."""
    return _tailsafe.cost_tail_stats([float(c) for c in costs], float(alpha), float(limit))


def envs():
    """[(name, summary)] of the tasks."""
    return _tailsafe.envs()


def algos():
    """[(name, summary)] of the algorithms."""
    return _tailsafe.algos()


def split_seed(seed, index):
    """The seed of child stream `index` of master seed `seed` (core::Rng::Split)."""
    return _tailsafe.split_seed(int(seed), int(index))
