#!/usr/bin/env python3
"""The figure of a valve fit: `valverl fit` runs it on its report directory.

  /usr/bin/python3 tools/fit/fit_report.py REPORT_DIR     # reads traces.csv, fit.json; writes fit.png

Panels: measured against simulated angle on the first episode of each log (the fitted valve's
mean replay and one noisy replay), the staircase loops overlaid (mean angle per level, up and
down branches, log against the fit's mean replay), and each fitted parameter over its base
value with its 1-sigma bar (unidentifiable ones are grey, at 1).
"""
import csv
import json
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(report):
    rows = defaultdict(lambda: defaultdict(list))
    with open(os.path.join(report, "traces.csv")) as f:
        for r in csv.DictReader(f):
            key = (r["set"], r["log"], r["experiment"])
            rows[key][int(r["episode"])].append(
                (float(r["pwm"]), float(r["angle"]), float(r["mean"]), float(r["noisy"])))
    with open(os.path.join(report, "fit.json")) as f:
        fit = json.load(f)
    return rows, fit


def staircase_levels(ep):
    """Mean angle over the last half of each constant-PWM hold, split into up and down."""
    pwm = np.array([s[0] for s in ep])
    holds, start = [], 0
    for t in range(1, len(pwm) + 1):
        if t == len(pwm) or pwm[t] != pwm[start]:
            holds.append((start, t))
            start = t
    up, down, top = [], [], max(pwm)
    reached = False
    for a, b in holds:
        h = (a + b) // 2
        seg = np.array([s[1:3] for s in ep[h:b]])
        (down if reached else up).append((pwm[a], seg[:, 0].mean(), seg[:, 1].mean()))
        if pwm[a] == top:
            reached = True
            down.append(up[-1])
    return np.array(up), np.array(down)


def main():
    report = sys.argv[1]
    rows, fit = load(report)
    keys = sorted(rows.keys())
    n = len(keys)
    stair = [k for k in keys if k[2] == "staircase"]
    ncols = 2
    nrows = (n + 1) // 2 + 1
    fig = plt.figure(figsize=(12, 3.2 * nrows))
    for i, key in enumerate(keys):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        ep_id = sorted(rows[key].keys())[0]
        ep = np.array(rows[key][ep_id])
        t = np.arange(len(ep)) * 0.05
        ax.plot(t, ep[:, 1], lw=0.8, color="k", label="measured")
        ax.plot(t, ep[:, 2], lw=1.0, color="C0", label="fit, mean replay")
        ax.plot(t, ep[:, 3], lw=0.6, color="C1", alpha=0.7, label="fit, noisy replay")
        ax2 = ax.twinx()
        ax2.plot(t, ep[:, 0], lw=0.5, color="C2", alpha=0.5)
        ax2.set_ylabel("PWM", color="C2")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"{key[0]}: {os.path.basename(key[1])} ({key[2]}), episode {ep_id}",
                     fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("normalised angle")
        if i == 0:
            ax.legend(fontsize=7, loc="lower left")
    ax = fig.add_subplot(nrows, ncols, 2 * nrows - 1)
    for j, key in enumerate(stair):
        for ep_id in sorted(rows[key].keys()):
            up, down = staircase_levels(rows[key][ep_id])
            lab = ep_id == sorted(rows[key].keys())[0]
            ax.plot(up[:, 0], up[:, 1], "k-", lw=0.6, alpha=0.6,
                    label="measured" if lab and j == 0 else None)
            ax.plot(down[:, 0], down[:, 1], "k--", lw=0.6, alpha=0.6)
            ax.plot(up[:, 0], up[:, 2], "C0-", lw=1.0, label="fit (mean)" if lab and j == 0 else None)
            ax.plot(down[:, 0], down[:, 2], "C0--", lw=1.0)
    ax.set_xlabel("PWM")
    ax.set_ylabel("angle (up solid, down dashed)")
    ax.set_title("staircase loops", fontsize=9)
    if stair:
        ax.legend(fontsize=7)
    ax = fig.add_subplot(nrows, ncols, 2 * nrows)
    ps = fit["parameters"]
    names = [p["name"] for p in ps]
    ratio = [p["value"] / p["base"] if p["base"] else 1.0 for p in ps]
    err = [(p["std"] or 0.0) / p["base"] if p["base"] and p["identifiable"] else 0.0 for p in ps]
    colors = ["C0" if p["identifiable"] else "0.7" for p in ps]
    y = np.arange(len(ps))
    ax.barh(y, np.array(ratio) - 1.0, left=1.0, xerr=err, color=colors)
    if ps and "true" in ps[0]:
        ax.plot([p["true"] / p["base"] if p["base"] else 1.0 for p in ps], y, "kx",
                label="true")
        ax.legend(fontsize=7)
    ax.axvline(1.0, color="k", lw=0.5)
    ax.set_yticks(y)
    ax.set_yticklabels(names, fontsize=8)
    ax.set_xlabel("fitted / base (1 sigma)")
    ax.set_title("parameters (grey: not identifiable, left at base)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(report, "fit.png"), dpi=90)


if __name__ == "__main__":
    main()
