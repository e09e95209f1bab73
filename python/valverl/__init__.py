"""valverl from Python: the valve (and ARX) envs with Gymnasium's API, vector envs stepped
in C++, guides, trained policies, training and run files. docs/python.md is the guide.

    import valverl
    env = valverl.make("valve1", schedule="5s")
    obs, info = env.reset(seed=0)
    pi = valverl.guide("pi", env)
    obs, reward, terminated, truncated, info = env.step(pi(obs))
"""

from . import _core
from ._core import BackendError, ConfigError, EvalTally, UnknownNameError
from .envs import Spec, Task, ValverlEnv, ValverlVectorEnv, make, make_vec
from .runs import Guide, Policy, Run, guide, load_policy, read_run, train
from .spaces import HAVE_GYMNASIUM, FallbackBox

__all__ = [
    "BackendError",
    "ConfigError",
    "EvalTally",
    "FallbackBox",
    "Guide",
    "Policy",
    "Run",
    "Spec",
    "Task",
    "UnknownNameError",
    "ValverlEnv",
    "ValverlVectorEnv",
    "env_types",
    "gym_ids",
    "guide",
    "guide_types",
    "load_policy",
    "make",
    "make_vec",
    "read_run",
    "train",
    "valves",
]


def env_types():
    """The registered env types (valve, arx, hardware, ...)."""
    return list(_core.env_types())


def guide_types():
    """The registered guides (pi, ...)."""
    return list(_core.guide_types())


def valves():
    """The embedded valves (valve1, valve2, valve3 and their variants)."""
    return list(_core.valves())


def gym_ids():
    """Gymnasium ids and the valverl.make arguments behind each: one per embedded valve
    ("valverl/Valve1-v0", "valverl/Valve1_vehicle-v0", ...) and the ARX env."""
    ids = {f"valverl/{v[0].upper()}{v[1:]}-v0": {"name_or_file": v} for v in valves()}
    ids["valverl/Arx-v0"] = {"name_or_file": "arx"}
    return ids


def _register_gymnasium():
    import gymnasium

    for gym_id, kwargs in gym_ids().items():
        if gym_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=gym_id,
            entry_point="valverl.envs:make",
            vector_entry_point="valverl.envs:make_vec",
            kwargs=dict(kwargs),
        )


if HAVE_GYMNASIUM:
    _register_gymnasium()
