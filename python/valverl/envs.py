"""valverl's environments with Gymnasium's API (1.x): make() and make_vec().

Episodes are `valverl eval`'s: reset(seed=S) starts the random streams (references, valve,
noise) that `valverl eval --seed S` starts, and each reset() without a seed continues them,
so N episodes from Python are `valverl eval --episodes N --seed S`'s N episodes.
"""

import json
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from . import _core
from .spaces import HAVE_GYMNASIUM, Box

if HAVE_GYMNASIUM:
    import gymnasium

    _EnvBase = gymnasium.Env
    _VectorBase = gymnasium.vector.VectorEnv
else:
    _EnvBase = object
    _VectorBase = object


def _yaml_value(v):
    """A Python value as YAML flow text (what `--set key=value` parses)."""
    if isinstance(v, np.generic):
        v = v.item()
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return ".nan"
        if math.isinf(v):
            return ".inf" if v > 0 else "-.inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_yaml_value(x) for x in list(v)) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))}: {_yaml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"valverl: a value of type {type(v).__name__} is not a config value: {v!r}")


def overrides(keys, prefix=""):
    """Keyword arguments as the CLI's `--set key.path=value` assignments (dicts nest)."""
    out = []
    for k, v in keys.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out += overrides(v, path + ".")
        else:
            out.append(f"{path}={_yaml_value(v)}")
    return out


def _float64(dtype):
    dtype = np.dtype(dtype)
    if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype: {dtype} is not float32 or float64")
    return dtype == np.dtype(np.float64)


def _seed(seed, who="seed"):
    if seed is None:
        return None
    if isinstance(seed, (bool, float)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{who}: expected an integer in [0, 2^64), got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"{who}: value {seed} is out of range [0, 2^64)")
    return seed


@dataclass
class Task:
    """What a valverl env says of itself (its EnvSpec): observation names, U (of the first
    input channel), period, time limit, the numbers it publishes for guides (pi.r0, pi.r1,
    arx.a, ...) and its input channels (actions: one {name, min, max} each)."""

    name: str
    observation_names: list
    control_min: float
    control_max: float
    period_s: float
    max_episode_steps: int
    metadata: dict = field(default_factory=dict)
    actions: list = field(default_factory=list)

    @classmethod
    def of(cls, spec):
        return cls(spec["name"], list(spec["observation_names"]), spec["control_min"],
                   spec["control_max"], spec["period_s"], spec["max_episode_steps"],
                   dict(spec["metadata"]), [dict(c) for c in spec["actions"]])


@dataclass
class Spec:
    """Gymnasium's EnvSpec fields, where gymnasium does not import (else its EnvSpec)."""

    id: str
    entry_point: str = "valverl.envs:make"
    max_episode_steps: int = None
    kwargs: dict = field(default_factory=dict)
    nondeterministic: bool = False
    vector_entry_point: str = "valverl.envs:make_vec"


def _gym_spec(name, keys, steps):
    """The env's EnvSpec: id valverl/<name>-v0 (a file: its base name), as the registry's."""
    kwargs = {"name_or_file": name, **keys}
    stem = os.path.splitext(os.path.basename(os.fspath(name)))[0]
    stem = re.sub(r"[^A-Za-z0-9_]", "_", stem) or "env"
    gym_id = f"valverl/{stem[0].upper()}{stem[1:]}-v0"
    if HAVE_GYMNASIUM:
        return gymnasium.envs.registration.EnvSpec(
            id=gym_id, entry_point="valverl.envs:make", vector_entry_point="valverl.envs:make_vec",
            max_episode_steps=steps, kwargs=kwargs)
    return Spec(id=gym_id, max_episode_steps=steps, kwargs=kwargs)


def _action_bounds(spec):
    """Per-channel lower and upper bounds (float32 arrays of the env's action size)."""
    low = np.array([c["min"] for c in spec["actions"]], dtype=np.float32)
    high = np.array([c["max"] for c in spec["actions"]], dtype=np.float32)
    return low, high


def _spaces(spec, dtype):
    n = len(spec["observation_names"])
    obs = Box(low=-np.inf, high=np.inf, shape=(n,), dtype=dtype)
    low, high = _action_bounds(spec)
    act = Box(low=low, high=high, shape=low.shape, dtype=np.float32)
    return obs, act


class ValverlEnv(_EnvBase):
    """One valverl env (any registered type) with Gymnasium's API.

    env.task describes it (observation names, U, period, time limit, published numbers);
    env.spec is Gymnasium's EnvSpec. Observations are float32 arrays (dtype=np.float64 gives the env's doubles exactly);
    reward = -cost; info has reference, angle (the true angle), error (the error the MSE
    squares), clamped, control and step. A step after the episode ended raises RuntimeError.
    """

    metadata = {"render_modes": []}

    def __init__(self, name="valve1", dtype=np.float32, **keys):
        self._core = _core.Env(str(name), overrides(keys), _float64(dtype))
        s = self._core.spec
        self.task = Task.of(s)
        self.observation_space, self.action_space = _spaces(s, dtype)
        self.metadata = {"render_modes": [], "render_fps": 1.0 / s["period_s"]}
        self.render_mode = None
        self.spec = _gym_spec(name, keys, s["max_episode_steps"])
        # One call into C++ a step: the bound method itself, no Python frame around it.
        self.step = self._core.step

    def reset(self, *, seed=None, options=None):
        """(obs, info). A seed restarts the env's streams (as `valverl eval --seed`)."""
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not supported (none are)")
        seed = _seed(seed)
        if HAVE_GYMNASIUM:
            super().reset(seed=seed)  # seeds self.np_random, as Gymnasium's envs do
        return self._core.reset(seed)

    def step(self, action):
        """(obs, reward, terminated, truncated, info) for an action of shape (action size,)
        (a float for a single-input env)."""
        return self._core.step(action)

    def config(self):
        """The env's config with every default filled in, as YAML text."""
        return self._core.resolved_config()

    def close(self):
        pass

    def __repr__(self):
        return f"<ValverlEnv {self.task.name}>"


def make(name_or_file="valve1", dtype=np.float32, **keys):
    """An env by registered type ("valve", "arx"), valve ("valve1"), or YAML file (an
    experiment's `env:` section, a valve parameter file, an env section); keyword arguments
    set env keys (schedule="5s", episode_steps=400, noise={"output_std": 0.01}). A tracking
    schedule without episode_steps runs 400 steps, as `valverl eval --schedule` does."""
    return ValverlEnv(name_or_file, dtype=dtype, **keys)


class ValverlVectorEnv(_VectorBase):
    """num_envs envs stepped in C++ in one call, numpy arrays in and out, with Gymnasium
    1.x's next-step autoreset. reset(seed=S) seeds env i with S + i (a list: one each)."""

    def __init__(self, name="valve1", num_envs=1, dtype=np.float32, **keys):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        self._core = _core.VecEnv(str(name), int(num_envs), overrides(keys), _float64(dtype))
        s = self._core.spec
        self.task = Task.of(s)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = _spaces(s, dtype)
        n, d = self.num_envs, len(s["observation_names"])
        self.observation_space = Box(-np.inf, np.inf, shape=(n, d), dtype=dtype)
        low, high = _action_bounds(s)
        self.action_space = Box(low=np.tile(low, (n, 1)), high=np.tile(high, (n, 1)),
                                shape=(n, len(low)), dtype=np.float32)
        self.metadata = {"render_modes": [], "render_fps": 1.0 / s["period_s"]}
        if HAVE_GYMNASIUM:
            self.metadata["autoreset_mode"] = gymnasium.vector.AutoresetMode.NEXT_STEP
        self.render_mode = None
        self.spec = None
        self.closed = False
        self._seeded = False
        self.step = self._core.step

    def reset(self, *, seed=None, options=None):
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not supported (none are)")
        if seed is None:
            # Envs never seeded start as seed=0 would (env i from i), not all from the same
            # streams: N copies of one episode would be N times the work for one sample.
            seeds = [None] * self.num_envs if self._seeded else list(range(self.num_envs))
        elif isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: {len(seed)} seeds for {self.num_envs} envs")
            seeds = [_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            base = _seed(seed)
            seeds = [_seed(base + i, f"seed + {i}") for i in range(self.num_envs)]
        self._seeded = True
        return self._core.reset(seeds)

    def step(self, actions):
        return self._core.step(actions)

    def close(self):
        self.closed = True

    def __repr__(self):
        return f"<ValverlVectorEnv {self.task.name} x {self.num_envs}>"


def make_vec(name_or_file="valve1", num_envs=1, dtype=np.float32, **keys):
    """num_envs copies of make(name_or_file, **keys) stepped together in C++."""
    return ValverlVectorEnv(name_or_file, num_envs, dtype=dtype, **keys)
