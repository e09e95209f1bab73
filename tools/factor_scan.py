#!/usr/bin/python3
"""One plant factor against TD3 and two PIs (docs/valve-model.md, "A third pass").

    /usr/bin/python3 tools/factor_scan.py NAME BASE_VALVE [KEY=VALUE ...]
        env: VALVERL (default build/experiments/valverl), SEEDS (3), EPISODES (200), OUT (runs/factor_scan)

Writes a valve file: BASE_VALVE's (an embedded name) with each plant KEY set to VALUE (added to
the plant section where the base has no such key). Then, on that valve:
  - the paper's PI (the base valve's published gains) on the runs' evaluation references
    (seed 1000, 10 episodes);
  - a PI tuned for it by tools/pi_grid.py's grid on references of seed 7 (30 episodes), on the
    same evaluation references;
  - TD3 with the paper's settings (experiments/td3_valve1.yaml with the valve set), seeds
    0..SEEDS-1, EPISODES episodes evaluated every 5;
and prints one JSON line (appended to OUT/results.jsonl): both PIs' MSEs, the tuned gains, and
per seed TD3's first evaluation strictly below each PI (null: none) and its best evaluation.
"""
import json
import os
import re
import subprocess
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pi_grid import KI, KP, mse  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VALVERL = os.environ.get("VALVERL", os.path.join(ROOT, "build/experiments/valverl"))
OUT = os.environ.get("OUT", "runs/factor_scan")


def variant(name, base, changes):
    txt = open(os.path.join(ROOT, "envs/valves", base + ".yaml")).read()
    for k, v in changes.items():
        txt, n = re.subn(rf"^(  {k}:) [^#\n]*", rf"\1 {v} ", txt, flags=re.M)
        if n == 0:
            txt = txt.rstrip("\n") + f"\n  {k}: {v}\n"
    txt = re.sub(r"^name: .*", f"name: {name}", txt, flags=re.M)
    path = os.path.join(OUT, "valves", name + ".yaml")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    open(path, "w").write(txt)
    return path


def first_below(ep, m, target):
    i = np.nonzero(m < target)[0]
    return int(ep[i[0]]) if len(i) else None


def main():
    name, base = sys.argv[1], sys.argv[2]
    changes = dict(kv.split("=", 1) for kv in sys.argv[3:])
    seeds, episodes = int(os.environ.get("SEEDS", 3)), int(os.environ.get("EPISODES", 200))
    valve = variant(name, base, changes)
    paper = mse(VALVERL, valve, 1000, 10)
    _, ki, kp = min((mse(VALVERL, valve, 7, 30, (-i - p, p)), i, p) for i in KI for p in KP)
    tuned = mse(VALVERL, valve, 1000, 10, (-ki - kp, kp))
    out = os.path.join(OUT, "runs", name)
    subprocess.check_call([VALVERL, "train", os.path.join(ROOT, "experiments/td3_valve1.yaml"),
                           "--set", f"env.valve={valve}", "--set", f"episodes={episodes}",
                           "--set", "eval.every=5", "--set", "checkpoint_every=0",
                           "--seeds", f"0-{seeds - 1}", "--jobs", "1", "--out", out, "--quiet"])
    runs = []
    for root, _, files in sorted(os.walk(out)):
        if "run.h5" in files:
            with h5py.File(os.path.join(root, "run.h5")) as f:
                runs.append((f["tables/eval/episode"][:], f["tables/eval/mse"][:]))
    r = dict(name=name, base=base, changes=changes, pi_paper=paper, pi_tuned=tuned, ki=ki, kp=kp,
             first_below_paper=[first_below(e, m, paper) for e, m in runs],
             first_below_tuned=[first_below(e, m, tuned) for e, m in runs],
             td3_best=[float(m.min()) for _, m in runs], episodes=episodes)
    print(json.dumps(r))
    with open(os.path.join(OUT, "results.jsonl"), "a") as f:
        f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
