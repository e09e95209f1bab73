"""Guides, trained policies, training and run files from Python."""

import os

import numpy as np

from . import _core
from .envs import Task, ValverlEnv, ValverlVectorEnv, overrides


def _core_env(env):
    """The C++ env behind a valverl env (or a Gymnasium wrapper around one)."""
    base = getattr(env, "unwrapped", env)
    if isinstance(base, ValverlVectorEnv):
        return base._core.env(0)
    if isinstance(base, ValverlEnv):
        return base._core
    raise TypeError(f"expected a valverl env (valverl.make or make_vec), got {type(env).__name__}")


class Guide:
    """A registered guide controller as a callable: obs (size,) -> action (1,), or a batch
    (n, size) -> (n, 1), float64 (the guide's own control, unrounded)."""

    def __init__(self, name, env, **keys):
        self._core = _core.Guide(str(name), overrides(keys), _core_env(env))

    def __call__(self, obs):
        return self._core(obs)

    def describe(self):
        return self._core.describe()

    def __repr__(self):
        return f"<valverl.Guide {self.describe()}>"


def guide(name, env, **keys):
    """The guide `name` ("pi": the paper's PI with the env's published gains; keys as the
    experiment's `guide:` section, e.g. gains="design") built for env's spec."""
    return Guide(name, env, **keys)


class Policy:
    """The trained agent of a run directory, deterministic: acts exactly as
    `valverl eval --policy RUN_DIR` (float64 observations give its inputs bit for bit)."""

    def __init__(self, run_dir):
        self.run_dir = os.fspath(run_dir)
        self._core = _core.Policy(self.run_dir)
        self.task = Task.of(self._core.spec)  # the env it was trained on (what it observes)

    def __call__(self, obs):
        return self._core(obs)

    def describe(self):
        return self._core.describe()

    def __repr__(self):
        return f"<valverl.Policy {self.run_dir}: {self.describe()}>"


def load_policy(run_dir):
    return Policy(run_dir)


def train(config, out=None, seed=None, episodes=None, quiet=True, resume=False, **keys):
    """Trains the experiment `config` (a YAML file) as `valverl train` does, in this process;
    keyword arguments are its `--set` overrides (dicts nest: agent={"actor_lr": 3e-4}).
    Returns the run directory. One seed a call (loop for several)."""
    for bad in ("seeds", "batched", "jobs"):
        if bad in keys:
            raise ValueError(f"valverl.train: '{bad}' is the CLI's multi-seed option; call "
                             "train() once per seed")
    args = ["train", os.fspath(config)]
    if out is None:
        raise ValueError("valverl.train: out= (the run directory) is required")
    args += ["--out", os.fspath(out)]
    if seed is not None:
        args += ["--seed", str(int(seed))]
    if episodes is not None:
        args += ["--episodes", str(int(episodes))]
    if quiet:
        args.append("--quiet")
    if resume:
        args.append("--resume")
    for a in overrides(keys):
        args += ["--set", a]
    code = _core.run_cli(args)
    if code != 0:
        raise RuntimeError(f"valverl train exited {code} (its message is on stderr): "
                           + " ".join(args))
    return os.fspath(out)


class Run:
    """A run read back: tables (name -> {column: array}), frames (pandas, if it imports),
    config (dict, if PyYAML imports; config_text always), attrs (the file's metadata)."""

    def __init__(self, path, tables, config_text, attrs):
        self.path = path
        self.tables = tables
        self.config_text = config_text
        self.attrs = attrs
        try:
            import yaml

            self.config = yaml.safe_load(config_text)
        except ImportError:
            self.config = None
        try:
            import pandas as pd

            self.frames = {k: pd.DataFrame(v) for k, v in tables.items()}
        except ImportError:
            self.frames = None

    @property
    def train(self):
        return self.tables.get("train", {})

    @property
    def eval(self):
        return self.tables.get("eval", {})

    def __repr__(self):
        rows = {k: len(next(iter(v.values()), [])) for k, v in self.tables.items()}
        return f"<valverl.Run {self.path} tables {rows}>"


def read_run(run_dir):
    """A run directory's run.h5 (or an HDF5 run file itself): its tables in column order."""
    import h5py

    path = os.fspath(run_dir)
    if os.path.isdir(path):
        path = os.path.join(path, "run.h5")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no run file (valverl train --out DIR writes DIR/run.h5)")
    with h5py.File(path, "r") as f:
        tables = {}
        for name, group in f.get("tables", {}).items():
            cols = group.attrs.get("columns")
            if cols is None:
                order = list(group.keys())
            elif isinstance(cols, (bytes, str)):
                text = cols.decode() if isinstance(cols, bytes) else cols
                order = [c for c in text.replace(",", " ").split() if c in group]
            else:
                order = [c.decode() if isinstance(c, bytes) else str(c) for c in cols]
            tables[name] = {c: np.asarray(group[c][:]) for c in order}
        config = f["config"][()] if "config" in f else b""
        config = config.decode() if isinstance(config, bytes) else str(config)
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    return Run(path, tables, config, attrs)
