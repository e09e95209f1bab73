#!/usr/bin/env python3
"""The figures of `valverl report` (paper Figs. 2-4; Fig. 5 is plot_curves.py).

  /usr/bin/python3 experiments/plots/report_figures.py --stats STATS.json \
      --manifest DIR/manifest.json --hysteresis H1.h5 H2.h5 H3.h5 --out REPORT_DIR
"""
import argparse
import json
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from learners import LABELS, color, series_order  # noqa: E402  (this directory)


def series_label(agent, seed_set, many_sets):
    label = LABELS.get(agent, agent)
    # "none": a controller with no training seed (the PI, the oracle) is the same on every set.
    return f"{label} ({seed_set})" if many_sets and seed_set not in ("", "none") else label


def fig2(paths, out):
    fig, axes = plt.subplots(2, len(paths), figsize=(4.2 * len(paths), 6.5), squeeze=False)
    for col, path in enumerate(paths):
        with h5py.File(path, "r") as f:
            ep = f["steps/episode"][:]
            t, a, u = f["steps/time_s"][:], f["steps/angle"][:], f["steps/control"][:]
            cfg = f["config"][()]
        cfg = cfg.decode() if isinstance(cfg, bytes) else cfg
        valve = next((ln.split(":")[1].strip() for ln in cfg.splitlines() if ln.strip().startswith("valve:")), "?")
        for r in np.unique(ep):
            m = ep == r
            axes[0, col].plot(t[m] - t[m][0], a[m], lw=0.8, label=f"trial {int(r) + 1}")
            axes[1, col].plot(u[m], a[m], lw=0.7, alpha=0.8)
        axes[0, col].set_title(valve)
        axes[0, col].set_xlabel("time in trial [s]")
        axes[1, col].set_xlabel("PWM")
        for ax in axes[:, col]:
            ax.set_ylabel("normalised angle")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Staircase test, 5 trials per valve (Fig. 2)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig2_hysteresis.png"), dpi=100)


def fig3(stats, out):
    rows = stats["across_valves"]
    groups = [("output", "output_noise_"), ("control", "control_noise_")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    # One series per agent and seed set: a sweep that mixes selection and held-out seeds shows both.
    sets = sorted({r.get("seed_set", "") for r in rows})
    series = [(a, st) for a in series_order(r["agent"] for r in rows) for st in sets
              if any(r["agent"] == a and r.get("seed_set", "") == st for r in rows)]

    def row(agent, seed_set, scenario):
        return next((x for x in rows if x["agent"] == agent and x.get("seed_set", "") == seed_set
                     and x["scenario"] == scenario), None)

    for ax, (kind, prefix) in zip(axes, groups):
        levels = sorted({float(r["scenario"][len(prefix):]) for r in rows if r["scenario"].startswith(prefix)})
        levels = [0.0] + levels
        width = 0.8 / max(1, len(series))
        for k, (agent, seed_set) in enumerate(series):
            means, stds = [], []
            for lv in levels:
                r = row(agent, seed_set, "track5s" if lv == 0.0 else f"{prefix}{lv:g}")
                means.append(r["mean"] if r else np.nan)
                stds.append(r["std"] if r else 0.0)
            x = np.arange(len(levels)) + (k - (len(series) - 1) / 2) * width
            ax.bar(x, means, width, yerr=stds, capsize=2, color=color(agent),
                   label=series_label(agent, seed_set, len(sets) > 1))
        ax.set_xticks(np.arange(len(levels)))
        ax.set_xticklabels([f"{lv:g}" for lv in levels])
        ax.set_xlabel(f"{kind} noise std")
        ax.set_ylabel("MSE (mean ± std across valves)")
        ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    fig.suptitle("Robustness to noise, 5 s tracking schedule (Fig. 3)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig3_robustness.png"), dpi=100)


def series_of(tags):
    """A job's series as the tables name it (study/guide_comparison.cpp, tag_label)."""
    if "label" in tags:
        return tags["label"]
    return tags["agent"] + (":" + tags["variant"] if tags.get("variant") else "")


def fig4(manifest, out):
    jobs = [j for j in manifest["jobs"] if j["kind"] == "eval" and j["tags"]["scenario"] in ("track5s", "track2.5s")]
    valves = sorted({j["tags"]["valve"] for j in jobs})
    scen = ["track5s", "track2.5s"]
    fig, axes = plt.subplots(len(valves), 2, figsize=(13, 2.8 * len(valves)), squeeze=False, sharey=True)
    for row, valve in enumerate(valves):
        for col, sc in enumerate(scen):
            ax = axes[row, col]
            drawn_ref = False
            for agent in series_order(series_of(j["tags"]) for j in jobs):
                cand = [j for j in jobs if j["tags"]["valve"] == valve and j["tags"]["scenario"] == sc
                        and series_of(j["tags"]) == agent]
                if not cand:
                    continue
                # The lowest training seed the sweep ran (0 in the paper's study; 10 in a held-out one).
                cand.sort(key=lambda j: -1 if j["tags"].get("seed") is None else j["tags"]["seed"])
                path = cand[0]["done"].replace(".json", ".h5")
                if not os.path.exists(path):
                    continue
                with h5py.File(path, "r") as f:
                    m = f["steps/episode"][:] == 0
                    t, a, ref = f["steps/time_s"][:][m], f["steps/angle"][:][m], f["steps/reference"][:][m]
                if not drawn_ref:
                    ax.step(t, ref, where="post", color="k", lw=1.2, label="reference")
                    drawn_ref = True
                ax.plot(t, a, color=color(agent), lw=1.0, label=LABELS.get(agent, agent))
            ax.set_title(f"{valve}, reference change every {sc[5:]}", fontsize=9)
            ax.set_ylabel("angle")
            ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, ncol=5)
    fig.suptitle("Tracking, first evaluation episode, the lowest training seed (Fig. 4)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig4_tracking.png"), dpi=100)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stats", required=True)
    p.add_argument("--manifest", required=True)
    p.add_argument("--hysteresis", nargs="*", default=[])
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    stats = json.load(open(a.stats))
    manifest = json.load(open(a.manifest))
    if a.hysteresis:
        fig2(a.hysteresis, a.out)
    fig3(stats, a.out)
    fig4(manifest, a.out)


if __name__ == "__main__":
    main(sys.argv[1:])
