"""Env steps per second from Python against the C++ env's, measured in the same run.

The C++ figure is bench_env's BM_ValveEnvStep/valve1 (one ValveEnv::step: noise, clamping,
50 plant steps of 1 ms, sensor, cost, observation); the Python loops step the same env
(valve 1, output and control noise 0.01) with the same control sweep:
  - single: env.step(action) in a Python loop, a numpy action of shape (1,) each step
  - vec N: make_vec(N).step(actions) with (N, 1) actions, counted as N env steps a call
Rates are per CPU-second of this process (time.process_time), as Google Benchmark's
items_per_second is per CPU-second: on a loaded machine wall time would count the time the
process waited for a core. Measurements alternate (C++, Python, ...) --rounds times; the
median of each is reported.

    cmake --build build --target bench_env valverl_python
    PYTHONPATH=build/python /usr/bin/python3 benchmarks/bench_python.py
"""

import argparse
import json
import os
import statistics
import subprocess
import time

import numpy as np

import valverl

HERE = os.path.dirname(os.path.abspath(__file__))
KEYS = {"noise": {"output_std": 0.01, "control_std": 0.01}}


def sweep(t, lo, hi):
    """bench_env's control: the whole range U in 20-step halves."""
    return lo + (hi - lo) * (0.5 + 0.5 * (0.8 if (t // 20) % 2 else -0.6))


def cpp_rate(binary, min_time):
    out = subprocess.run(
        [binary, "--benchmark_filter=BM_ValveEnvStep/valve1$", "--benchmark_format=json",
         f"--benchmark_min_time={min_time}"],
        capture_output=True, text=True, check=True).stdout
    return json.loads(out)["benchmarks"][0]["steps_per_s"]


def single_rate(seconds):
    env = valverl.make("valve1", **KEYS)
    lo, hi = env.task.control_min, env.task.control_max
    actions = [np.array([sweep(t, lo, hi)], np.float32) for t in range(40)]
    env.reset(seed=1)
    step = env.step
    n, t0 = 0, time.process_time()
    while True:
        for k in range(1000):
            _, _, _, truncated, _ = step(actions[(n + k) % 40])
            if truncated:
                env.reset()
        n += 1000
        dt = time.process_time() - t0
        if dt >= seconds:
            return n / dt


def vec_rate(num_envs, seconds):
    venv = valverl.make_vec("valve1", num_envs, **KEYS)
    lo, hi = venv.task.control_min, venv.task.control_max
    actions = [np.full((num_envs, 1), sweep(t, lo, hi), np.float32) for t in range(40)]
    venv.reset(seed=1)
    step = venv.step
    calls, t0 = 0, time.process_time()
    while True:
        for k in range(50):
            step(actions[(calls + k) % 40])
        calls += 50
        dt = time.process_time() - t0
        if dt >= seconds:
            return calls * num_envs / dt


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bench-env", default=os.path.join(HERE, "..", "build", "benchmarks", "bench_env"),
                   help="the C++ benchmark binary")
    p.add_argument("--rounds", type=int, default=3, help="alternating measurements of each")
    p.add_argument("--seconds", type=float, default=2.0, help="CPU time per measurement")
    p.add_argument("--vec", default="1,8,64", help="make_vec sizes")
    p.add_argument("--json", help="write the medians to this file")
    args = p.parse_args()
    sizes = [int(s) for s in args.vec.split(",")]
    runs = {"cpp": [], "single": [], **{f"vec{n}": [] for n in sizes}}
    for _ in range(args.rounds):
        runs["cpp"].append(cpp_rate(args.bench_env, args.seconds))
        runs["single"].append(single_rate(args.seconds))
        for n in sizes:
            runs[f"vec{n}"].append(vec_rate(n, args.seconds))
    med = {k: statistics.median(v) for k, v in runs.items()}
    print(f"{'what':<26} {'env steps/s':>12} {'of C++':>8}   (median of {args.rounds}; all runs)")
    print(f"{'C++ ValveEnv::step':<26} {med['cpp']:>12,.0f} {1.0:>8.0%}   {[round(x) for x in runs['cpp']]}")
    print(f"{'Python env.step loop':<26} {med['single']:>12,.0f} {med['single'] / med['cpp']:>8.0%}   "
          f"{[round(x) for x in runs['single']]}")
    for n in sizes:
        k = f"vec{n}"
        print(f"{'make_vec(' + str(n) + ').step':<26} {med[k]:>12,.0f} {med[k] / med['cpp']:>8.0%}   "
              f"{[round(x) for x in runs[k]]}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"median": med, "runs": runs}, f, indent=2)


if __name__ == "__main__":
    main()
