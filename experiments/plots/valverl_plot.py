#!/usr/bin/env python3
"""Figures from valverl's HDF5 run files (schema: docs/run-format.md).

Run with Debian's interpreter, which has python3-matplotlib and python3-h5py:
  /usr/bin/python3 experiments/plots/valverl_plot.py response RUN.h5 -o response.png
  /usr/bin/python3 experiments/plots/valverl_plot.py hysteresis STAIRCASE.h5 -o hysteresis.png
"""
import argparse
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def steps(f):
    return {k: f["steps"][k][:] for k in f["steps"].keys()}


def title_of(f):
    cmd = f.attrs.get("command", "")
    return cmd if isinstance(cmd, str) else cmd.decode()


def response(args):
    """Time response of a controller run: reference, angle, control (paper Fig. 4)."""
    with h5py.File(args.file, "r") as f:
        s = steps(f)
        title = title_of(f)
        mse = f["tables/episodes/mse"][:] if "tables/episodes" in f else None
    episodes = np.unique(s["episode"]).astype(int)
    chosen = episodes[: args.episodes]
    fig, axes = plt.subplots(2, len(chosen), figsize=(5.5 * len(chosen), 5), squeeze=False,
                             sharex="col", gridspec_kw={"height_ratios": [2, 1]})
    for col, ep in enumerate(chosen):
        m = s["episode"] == ep
        t = s["time_s"][m]
        ax, axu = axes[0, col], axes[1, col]
        ax.step(t, s["reference"][m], where="post", color="k", lw=1.2, label="reference")
        ax.plot(t, s["angle"][m], color="C0", lw=1.2, label="angle (sensor)")
        if not np.all(np.isnan(s["plate_angle"][m])):
            ax.plot(t, s["plate_angle"][m], color="C0", lw=0.6, ls=":", label="plate (true)")
        if np.any(s["observed_angle"][m] != s["angle"][m]):
            ax.plot(t, s["observed_angle"][m], color="C2", lw=0.5, alpha=0.5, label="observed")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("normalised angle")
        label = f"episode {ep}"
        if mse is not None and ep < len(mse):
            label += f"  (MSE {mse[ep]:.4g})"
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
        axu.step(t, s["control"][m], where="post", color="C3", lw=1.0, label="control")
        if np.any(s["applied_control"][m] != s["control"][m]):
            axu.plot(t, s["applied_control"][m], color="C1", lw=0.5, alpha=0.6, label="applied")
        axu.set_ylabel("PWM")
        axu.set_xlabel("time [s]")
        axu.grid(alpha=0.3)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output, dpi=args.dpi)
    print(args.output)


def hysteresis(args):
    """Staircase test (paper Fig. 2): time responses and angle-vs-PWM loops, all repeats."""
    with h5py.File(args.file, "r") as f:
        s = steps(f)
        title = title_of(f)
        lv = {k: f["tables/levels"][k][:] for k in f["tables/levels"].keys()}
    fig, (ax_t, ax_l) = plt.subplots(1, 2, figsize=(11, 4))
    repeats = np.unique(s["episode"]).astype(int)
    # Trials overlaid on their own time axis, so the trial-to-trial spread shows.
    for r in repeats:
        m = s["episode"] == r
        t = s["time_s"][m] - s["time_s"][m][0]
        ax_t.plot(t, s["angle"][m], lw=0.9, label=f"trial {r + 1}")
        ax_l.plot(s["control"][m], s["angle"][m], lw=0.6, alpha=0.7, color=f"C{r % 10}")
    ax_t2 = ax_t.twinx()
    m0 = s["episode"] == repeats[0]
    ax_t2.step(s["time_s"][m0] - s["time_s"][m0][0], s["control"][m0], where="post", color="k",
               lw=0.8, alpha=0.5)
    ax_t2.set_ylabel("PWM (black)")
    ax_t.set_xlabel("time in trial [s]")
    ax_t.set_ylabel("normalised angle")
    ax_t.legend(fontsize=7)
    ax_t.grid(alpha=0.3)
    ax_l.errorbar(lv["pwm"], lv["up_mean"], yerr=lv["up_std"], fmt="o-", color="C3", ms=3,
                  capsize=2, label="up branch (mean ± std)")
    ax_l.errorbar(lv["pwm"], lv["down_mean"], yerr=lv["down_std"], fmt="s--", color="C0", ms=3,
                  capsize=2, label="down branch (mean ± std)")
    ax_l.set_xlabel("PWM")
    ax_l.set_ylabel("normalised angle")
    ax_l.legend(fontsize=7)
    ax_l.grid(alpha=0.3)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output, dpi=args.dpi)
    print(args.output)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="figure", required=True)
    r = sub.add_parser("response", help="time response of a controller run")
    r.add_argument("file")
    r.add_argument("-o", "--output", default="response.png")
    r.add_argument("--episodes", type=int, default=2, help="how many episodes to draw")
    r.set_defaults(fn=response)
    h = sub.add_parser("hysteresis", help="staircase test: time responses and loops")
    h.add_argument("file")
    h.add_argument("-o", "--output", default="hysteresis.png")
    h.set_defaults(fn=hysteresis)
    for q in (r, h):
        q.add_argument("--dpi", type=int, default=110)
    args = p.parse_args(argv)
    args.fn(args)


if __name__ == "__main__":
    main(sys.argv[1:])
