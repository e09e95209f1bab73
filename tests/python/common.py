"""What the Python tests share: the valverl binary they compare against, run as the CLI."""

import json
import os
import subprocess
import sys
import tempfile

SOURCE_DIR = os.environ.get(
    "VALVERL_SOURCE_DIR", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
)
BIN = os.environ.get("VALVERL_BIN", os.path.join(SOURCE_DIR, "build", "experiments", "valverl"))
if not os.environ.get("PYTHONPATH"):
    sys.path.insert(0, os.path.join(SOURCE_DIR, "build", "python"))


def cli(*args, check=True):
    """`valverl ARGS...`: (exit code, stdout, stderr)."""
    p = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"valverl {' '.join(map(str, args))} exited {p.returncode}:\n{p.stderr}")
    return p.returncode, p.stdout, p.stderr


def eval_json(*args):
    """`valverl eval ARGS... --json` as a dict (its doubles round-trip exactly)."""
    return json.loads(cli("eval", *args, "--json")[1])


def run_episodes(env, policy, episodes, seed):
    """valverl's evaluate() in Python: episode k after reset(seed) once; per episode the sum
    of info["error"]**2, summed into EvalTally as evaluate() does (core/evaluation.cpp)."""
    import valverl

    tally = valverl.EvalTally()
    sums = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        sq = cost = 0.0
        steps = 0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            sq += info["error"] * info["error"]
            cost += -reward
            steps += 1
            if terminated or truncated:
                break
        tally.add_episode(sq, cost, steps)
        sums.append((sq, cost, steps))
    return tally.result(), sums


def tmpdir():
    return tempfile.mkdtemp(prefix="valverl_py_")
