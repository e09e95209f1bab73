"""Against a real gymnasium (not in Debian 12, so not run by ctest): gymnasium's check_env on
valverl's envs, its registry and make_vec, and its SyncVectorEnv against valverl.make_vec.

    PYTHONPATH=build/python:/path/to/gymnasium /usr/bin/python3 tests/python/check_with_gymnasium.py
"""

import numpy as np

import gymnasium
from gymnasium.utils.env_checker import check_env

import valverl

assert valverl.HAVE_GYMNASIUM
print("gymnasium", gymnasium.__version__)
for name in valverl.valves() + ["arx"]:
    check_env(valverl.make(name), skip_render_check=True)
    print("check_env passed:", name)
for gym_id in valverl.gym_ids():
    env = gymnasium.make(gym_id)
    env.reset(seed=3)
    env.step(env.action_space.sample())
    venv = gymnasium.make_vec(gym_id, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    venv.step(venv.action_space.sample())
print("gymnasium.make and make_vec:", len(valverl.gym_ids()), "ids")
gymnasium.make(valverl.make("experiments/td3_valve1.yaml").spec)  # a file's spec, remade

# Gymnasium's own vector env over single valverl envs steps exactly as make_vec (next-step
# autoreset, env i seeded S + i).
sync = gymnasium.vector.SyncVectorEnv(
    [lambda: valverl.make("valve1", episode_steps=5) for _ in range(3)])
ours = valverl.make_vec("valve1", 3, episode_steps=5)
a, _ = sync.reset(seed=7)
b, _ = ours.reset(seed=7)
assert np.array_equal(a, b)
rng = np.random.default_rng(0)
for t in range(23):
    act = rng.uniform(0, 0.8, (3, 1)).astype(np.float32)
    ra, rb = sync.step(act), ours.step(act)
    for k in range(4):
        assert np.array_equal(ra[k], rb[k]), (t, k, ra[k], rb[k])
print("SyncVectorEnv == make_vec over 23 steps (4 autoresets per env)")
