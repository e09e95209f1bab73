"""A sweep's learning curves from Python: every training run of a sweep directory read into
one pandas DataFrame (valverl.read_run), one curve per experiment (median and range over
seeds of the periodic evaluation MSE), and the PI's MSE on the same evaluation references
(valverl.make on the run's own config.yaml, valverl.guide("pi")).

    valverl sweep experiments/sweeps/smoke.yaml --out runs/smoke --jobs 2
    PYTHONPATH=build/python /usr/bin/python3 examples/python/sweep_curves.py runs/smoke --out curves.png
"""

import argparse
import glob
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import valverl  # noqa: E402


def read_sweep(sweep_dir):
    """One row per evaluation of every run: experiment, seed, episode, mse, ..."""
    frames = []
    for path in sorted(glob.glob(os.path.join(sweep_dir, "runs", "*", "run.h5"))):
        run = valverl.read_run(path)
        df = run.frames["eval"].copy()
        df["experiment"] = run.config.get("label") or run.config["name"]
        df["seed"] = run.config["seed"]
        df["run_dir"] = os.path.dirname(path)
        frames.append(df)
    if not frames:
        raise SystemExit(f"{sweep_dir}: no runs/*/run.h5 (is it a valverl sweep --out directory?)")
    return pd.concat(frames, ignore_index=True)


def pi_mse(run_dir):
    """The PI on the run's evaluation references: its env, eval schedule, episodes and seed."""
    run = valverl.read_run(run_dir)
    ev = run.config["eval"]
    keys = {"schedule": ev["schedule"]} if ev.get("schedule") else {}
    env = valverl.make(os.path.join(run_dir, "config.yaml"), dtype="float64", **keys)
    pi = valverl.guide("pi", env)
    tally = valverl.EvalTally()
    for ep in range(ev["episodes"]):
        obs, _ = env.reset(seed=ev["seed"] if ep == 0 else None)
        sq = cost = 0.0
        steps, done = 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(pi(obs))
            sq, cost, steps, done = sq + info["error"] ** 2, cost - reward, steps + 1, terminated or truncated
        tally.add_episode(sq, cost, steps)
    return tally.result()["mse"]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("sweep_dir")
    p.add_argument("--out", default="curves.png", help="the figure (PNG)")
    p.add_argument("--csv", help="also write the table of every evaluation here")
    p.add_argument("--json", help="also write each experiment's PI MSE here")
    args = p.parse_args()
    df = read_sweep(args.sweep_dir)
    if args.csv:
        df.to_csv(args.csv, index=False)
    curves = df.groupby(["experiment", "episode"])["mse"].agg(["median", "min", "max", "count"])
    print(curves.to_string(float_format=lambda x: f"{x:.6f}"))
    fig, ax = plt.subplots(figsize=(7, 4))
    pis = {}
    for name, c in curves.groupby(level="experiment"):
        episodes = c.index.get_level_values("episode")
        line, = ax.plot(episodes, c["median"], label=f"{name} ({int(c['count'].max())} seeds)")
        ax.fill_between(episodes, c["min"], c["max"], color=line.get_color(), alpha=0.2)
        first = df[df.experiment == name].run_dir.iloc[0]
        pis[name] = pi_mse(first)
        ax.axhline(pis[name], color=line.get_color(), ls="--", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("training episode")
    ax.set_ylabel("evaluation MSE (dashed: the PI's)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"pi_mse": pis, "evaluations": len(df)}, f, indent=2)


if __name__ == "__main__":
    main()
