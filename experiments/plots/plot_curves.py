#!/usr/bin/env python3
"""Learning curves of a directory of valverl runs (paper Fig. 5).

Finds every run.h5 under DIR, groups the runs by label (and valve), and plots the
per-episode training cost (the cumulative cost of each 100-step episode, smoothed over a
window) as the mean over seeds with a 95 % bootstrap confidence band; a second panel shows
the evaluation MSE on the fixed evaluation references, with the guide's (PI's) MSE as a
dashed line. By default the curves are averaged over the valves, as in the paper's figure;
--per-valve draws one column per valve.

  /usr/bin/python3 experiments/plots/plot_curves.py runs/paper -o learning_curves.png
"""
import argparse
import json
import glob
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import yaml  # noqa: E402

from learners import color, label as series_name, series_order  # noqa: E402  (this directory)


def read_run(path):
    with h5py.File(path, "r") as f:
        cfg = f["config"][()]
        cfg = yaml.safe_load(cfg.decode() if isinstance(cfg, bytes) else cfg)
        agent_section = cfg.get("agent") or {}
        agent = str(agent_section.get("type"))
        if agent_section.get("base"):
            agent += "_" + str(agent_section["base"])
        label = str(cfg["label"]) if cfg.get("label") else agent
        valve = (cfg.get("env") or {}).get("valve")
        t = f["tables/train"]
        e = f["tables/eval"]
        return {
            "agent": agent, "label": label, "valve": valve,
            "episode": t["episode"][:], "cost": t["cost"][:],
            "eval_episode": e["episode"][:], "eval_mse": e["mse"][:],
        }


def smooth(y, w):
    if w <= 1:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    out = np.empty_like(y)
    for i in range(len(y)):
        lo = max(0, i + 1 - w)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def mean_ci(rows, rng, resamples=1000):
    """Mean over axis 0 and a percentile bootstrap 95 % CI of that mean."""
    rows = np.asarray(rows)
    m = rows.mean(axis=0)
    if rows.shape[0] < 2:
        return m, m, m
    idx = rng.integers(0, rows.shape[0], size=(resamples, rows.shape[0]))
    boots = rows[idx].mean(axis=1)
    return m, np.percentile(boots, 2.5, axis=0), np.percentile(boots, 97.5, axis=0)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir")
    p.add_argument("-o", "--out", default="learning_curves.png")
    p.add_argument("--smooth", type=int, default=20, help="moving-average window [episodes]")
    p.add_argument("--per-valve", action="store_true", help="one column per valve")
    p.add_argument("--references", help="stats.json of `valverl stats --json`/`report`: draw the PI's and the "
                   "oracle's MSE on the runs' evaluation references")
    p.add_argument("--linear-x", action="store_true",
                   help="linear episode axis (default: linear to 100 episodes, logarithmic beyond, where the "
                        "sample-efficiency question is decided early)")
    args = p.parse_args()
    references = {}
    if args.references:
        with open(args.references) as f:
            for e in json.load(f).get("sample_efficiency", []):
                references[e["valve"]] = (e["pi_mse"], e["oracle_mse"])
    paths = sorted(glob.glob(os.path.join(args.dir, "**", "run.h5"), recursive=True))
    runs = [read_run(path) for path in paths]
    if not runs:
        sys.exit(f"plot_curves: no run.h5 under {args.dir}")
    valves = sorted({r["valve"] for r in runs})
    labels = series_order({r["label"] for r in runs if r["agent"] != "guide"})
    band = 0.25 if len(labels) <= 3 else 0.12
    columns = valves if args.per_valve else ["all"]
    rng = np.random.default_rng(0)
    fig, axes = plt.subplots(2, len(columns), figsize=(6 * len(columns), 7), squeeze=False, sharex="col")
    for col, v in enumerate(columns):
        sel = [r for r in runs if args.per_valve is False or r["valve"] == v]
        ax_c, ax_e = axes[0][col], axes[1][col]
        for label in labels:
            group = [r for r in sel if r["label"] == label and r["agent"] != "guide"]
            if not group:
                continue
            name, c = series_name(label), color(label)
            n = min(len(r["cost"]) for r in group)
            rows = [smooth(r["cost"][:n], args.smooth) for r in group]
            m, lo, hi = mean_ci(rows, rng)
            x = group[0]["episode"][:n]
            ax_c.plot(x, m, color=c, label=f"{name} ({len(group)} runs)")
            ax_c.fill_between(x, lo, hi, color=c, alpha=band)
            k = min(len(r["eval_mse"]) for r in group)
            m, lo, hi = mean_ci([r["eval_mse"][:k] for r in group], rng)
            xe = group[0]["eval_episode"][:k]
            ax_e.plot(xe, m, color=c, label=name)
            ax_e.fill_between(xe, lo, hi, color=c, alpha=band)
        refs = [references[x] for x in (valves if v == "all" else [v]) if x in references]
        if refs:
            ax_e.axhline(np.mean([r[0] for r in refs]), color="0.3", ls="--", lw=1, label="PI (paper's gains)")
            if all(r[1] is not None for r in refs):
                ax_e.axhline(np.mean([r[1] for r in refs]), color="0.3", ls=":", lw=1.2, label="oracle (MPC)")
        guides = [r for r in sel if r["agent"] == "guide"]
        if guides:
            ax_e.axhline(np.mean([g["eval_mse"][-1] for g in guides]), color=color("guide"),
                         ls="--", label="PI")
        ax_c.set_title("valves " + ", ".join(valves) + " (mean over runs)" if v == "all" else v)
        ax_c.set_ylabel(f"training cost per episode\n(moving mean over {args.smooth})")
        ax_e.set_ylabel("evaluation MSE")
        ax_e.set_yscale("log")
        ax_e.set_xlabel("episode")
        if not args.linear_x:
            ax_e.set_xscale("symlog", linthresh=100, linscale=1.5)
            ax_e.set_xlim(left=0)
        ax_c.legend()
        ax_e.legend()
        ax_c.grid(alpha=0.3)
        ax_e.grid(alpha=0.3)
    fig.suptitle("Learning curves: mean and 95 % bootstrap CI over seeds (cf. paper Fig. 5)", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
