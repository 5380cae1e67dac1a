"""PerceptFoam's drag-reduction task as a Gymnasium environment.

    import perceptfoam
    env = perceptfoam.make({"environment": "synthetic", "out": "runs/py"})
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

It is the task `driver rl` learns (docs/rl.md), with the learner left to you (Stable-Baselines3,
CleanRL, your own PyTorch):

- observation: the last `window` frames of the agent's 200 tap pressures, float32, shape
  (window, 200), oldest first (kinematic pressure, U = D = 1);
- action: (a_pos, a_vel) in [-1, 1]^2 (clipped): how far across the centreline the agent goes
  (-1 the centreline, +1 posMax out, always to the other side) and how fast;
- reward: the config's `reward` (default minus the agent's mean Cd over the move);
- info: cd, cl (the agent's mean over the move), y, y_target, time, duration, samples,
  reward_parts (every reward's parts, so a run can be re-scored);
- terminated is always False (the wake does not end); truncated after actionsPerEpisode actions.

The first reset() develops the flow (developTime units with the agent held on the centreline, in
OUT/developed: made once and shared with `driver rl --out OUT`), later ones go on from where the
flow is, as `driver rl`'s episodes do; reset(options={"restore": True}) returns to the developed
state instead, so that every episode starts from the same flow. The fluid is deterministic:
`seed` only seeds action_space.sample().

Config keys: environment (synthetic | openfoam), out (the folder; default a new temporary one),
name (this environment's folder inside out, default env0: two environments side by side need two
names), preset (paper, paperSmall (default), reduced, tiny) and stallTimeout; every other key is
a field of `driver rl`'s config (docs/config.md: window, actionsPerEpisode, developTime, mesh,
Re, bounds, reward, ...). A bad value raises ValueError naming the field and its allowed range.

close() (or leaving a `with` block) stops the flow and frees OUT/<name> at once for another
environment of the same name; a closed environment refuses reset and step.

With gymnasium importable, FlowEnv is a gymnasium.Env and its spaces are gymnasium.spaces.Box;
without it, the same methods and a small Box with shape, low, high, dtype, sample() and contains().
"""

import json
import os
import tempfile
from collections.abc import Mapping

import numpy as np

from . import _core
from ._core import SolverDiverged, SolverError

try:
    import gymnasium
    from gymnasium.spaces import Box
except ImportError:
    gymnasium = None

    class Box:
        """The part of gymnasium.spaces.Box an agent uses: bounds, shape, dtype, sampling."""

        def __init__(self, low, high, shape, dtype=np.float32):
            self.shape = tuple(shape)
            self.dtype = np.dtype(dtype)
            self.low = np.full(self.shape, low, dtype=self.dtype)
            self.high = np.full(self.shape, high, dtype=self.dtype)
            self._rng = np.random.default_rng()

        def seed(self, seed=None):
            self._rng = np.random.default_rng(seed)

        def sample(self):
            # Uniform where bounded; unbounded dimensions (the observations) draw a normal.
            bounded = np.isfinite(self.low) & np.isfinite(self.high)
            x = self._rng.standard_normal(self.shape)
            x = np.where(bounded, self._rng.uniform(np.where(bounded, self.low, 0),
                                                    np.where(bounded, self.high, 1)), x)
            return x.astype(self.dtype)

        def contains(self, x):
            x = np.asarray(x)
            return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

        def __repr__(self):
            return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


__all__ = ["make", "FlowEnv", "Box", "SolverError", "SolverDiverged"]

_Base = gymnasium.Env if gymnasium is not None else object


class FlowEnv(_Base):
    """The agent cylinder behind the obstacle: see the module's docstring."""

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, config=None, *, source="perceptfoam.make config"):
        config = dict(config or {})
        config.setdefault("out", tempfile.mkdtemp(prefix="perceptfoam-"))
        self._task = _core.TaskEnvironment(json.dumps(config), source)
        self.config = self._task.config
        self.actions_per_episode = self._task.actions_per_episode
        self.observation_space = Box(-np.inf, np.inf, (self._task.window, _core.TaskEnvironment.taps),
                                     np.float32)
        self.action_space = Box(-1.0, 1.0, (2,), np.float32)

    @property
    def folder(self):
        """OUT/<name>: this environment's flow (flow/) and its task.json."""
        return self._task.folder

    def reset(self, *, seed=None, options=None):
        if gymnasium is not None:
            super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        options = dict(options or {})
        restore = bool(options.pop("restore", False))
        if options:
            raise ValueError(f"reset: unknown options {sorted(options)} (allowed: restore)")
        return self._task.reset(restore)

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise ValueError(f"step: the action must be 2 finite numbers (a_pos, a_vel), not {action}")
        obs, reward, truncated, info = self._task.step(float(action[0]), float(action[1]))
        return obs, reward, False, truncated, info

    @property
    def closed(self):
        """True after close(): the flow is stopped and OUT/<name> is free for another environment."""
        return self._task.closed

    def close(self):
        """Stops the flow and releases OUT/<name>/.perceptfoam.lock; reset and step then raise."""
        self._task.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _read_config_file(path):
    """The JSON object of a config file, read as `driver` reads its config files (comments
    allowed). Errors name the file: FileNotFoundError, ValueError for invalid JSON or a value that
    is not an object of fields."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(2, "perceptfoam.make: no such config file", path)
    config = _core.read_config_file(path)  # ValueError "<path>: not valid JSON: ..."
    if not isinstance(config, dict):
        kind = {list: "array", str: "string", bool: "true/false", int: "number", float: "number",
                type(None): "null"}.get(type(config), type(config).__name__)
        raise ValueError(f"{path}: the configuration must be a JSON object of fields "
                         f'({{"environment": ..., "out": ...}}), not a JSON {kind}')
    return config


def make(config=None, **fields):
    """A FlowEnv from a dict (or the path of a JSON file, comments allowed) and keyword fields
    over it."""
    source = "perceptfoam.make config"
    if isinstance(config, (str, os.PathLike)):
        source = os.fspath(config)
        config = _read_config_file(config)
    elif config is not None and not isinstance(config, Mapping):
        raise TypeError("perceptfoam.make: config must be a dict of fields or the path of a JSON "
                        f"file, not a {type(config).__name__}")
    merged = dict(config or {})
    merged.update(fields)
    return FlowEnv(merged, source=source)
