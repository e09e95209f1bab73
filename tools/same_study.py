#!/usr/bin/python3
"""Are two sweep directories the same numbers? Every run's tables and every evaluation's result.

    /usr/bin/python3 tools/same_study.py DIR_A DIR_B [--rename OLD=NEW ...]

For a change that must not alter a whole study (tools/same_numbers.sh checks three runs; this
checks all of a sweep's): each run `DIR/runs/NAME/run.h5` of A is matched with B's run of the
same name (after replacing OLD by NEW in A's names, for experiments renamed between the two),
and every column of its `tables/train` and `tables/eval` is compared bit for bit, the wall-clock
column excepted; each evaluation `DIR/evals/NAME.json` is compared key by key, the metrics bit
for bit (the keys naming commands, paths, versions and times excepted). Prints one line per
difference and a summary; exit status 0 only if every run and evaluation of A is in B and
equal, and B has nothing A lacks.
"""
import argparse
import json
import os
import sys

import h5py
import numpy as np

SKIP_COLUMNS = {"wall_s"}
# Keys of an evaluation's JSON that name where and when it ran, not what it measured.
SKIP_KEYS = {"command", "command_line", "version", "policy", "out", "json_out", "run_dir",
             "wall_s", "time_s", "started", "finished", "host"}


def runs(d, rename):
    out = {}
    root = os.path.join(d, "runs")
    for name in sorted(os.listdir(root)) if os.path.isdir(root) else []:
        path = os.path.join(root, name, "run.h5")
        if os.path.exists(path):
            for old, new in rename:
                name = name.replace(old, new)
            out[name] = path
    return out


def evals(d, rename):
    out = {}
    root = os.path.join(d, "evals")
    for f in sorted(os.listdir(root)) if os.path.isdir(root) else []:
        if f.endswith(".json"):
            name = f
            for old, new in rename:
                name = name.replace(old, new)
            out[name] = os.path.join(root, f)
    return out


def compare_run(a, b):
    diffs = []
    with h5py.File(a) as fa, h5py.File(b) as fb:
        for table in ("tables/train", "tables/eval"):
            ca = set(fa[table].keys()) if table in fa else set()
            cb = set(fb[table].keys()) if table in fb else set()
            if ca != cb:
                diffs.append(f"{table}: columns {sorted(ca ^ cb)} in one only")
            for c in sorted((ca & cb) - SKIP_COLUMNS):
                x, y = fa[table][c][:], fb[table][c][:]
                if x.shape != y.shape:
                    diffs.append(f"{table}/{c}: {x.shape[0]} rows against {y.shape[0]}")
                elif x.tobytes() != y.tobytes():
                    i = int(np.nonzero(x.view(np.uint8) != y.view(np.uint8))[0][0] // x.itemsize)
                    diffs.append(f"{table}/{c}: first differs at row {i} ({x[i]!r} against {y[i]!r})")
    return diffs


def strip(j):
    if isinstance(j, dict):
        return {k: strip(v) for k, v in j.items() if k not in SKIP_KEYS}
    if isinstance(j, list):
        return [strip(v) for v in j]
    return j


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--rename", action="append", default=[], metavar="OLD=NEW")
    o = ap.parse_args()
    rename = [tuple(r.split("=", 1)) for r in o.rename]
    ra, rb = runs(o.a, rename), runs(o.b, [])
    ea, eb = evals(o.a, rename), evals(o.b, [])
    bad = 0
    for name in sorted(set(ra) ^ set(rb)):
        print(f"run {name}: only in {'A' if name in ra else 'B'}")
        bad += 1
    for name in sorted(set(ra) & set(rb)):
        for d in compare_run(ra[name], rb[name]):
            print(f"run {name}: {d}")
            bad += 1
    for name in sorted(set(ea) ^ set(eb)):
        print(f"eval {name}: only in {'A' if name in ea else 'B'}")
        bad += 1
    for name in sorted(set(ea) & set(eb)):
        ja, jb = strip(json.load(open(ea[name]))), strip(json.load(open(eb[name])))
        if ja != jb:
            keys = sorted(k for k in set(ja) | set(jb) if ja.get(k) != jb.get(k)) \
                if isinstance(ja, dict) and isinstance(jb, dict) else ["(whole)"]
            print(f"eval {name}: differs in {keys}")
            bad += 1
    n_runs, n_evals = len(set(ra) & set(rb)), len(set(ea) & set(eb))
    print(f"{n_runs} runs and {n_evals} evaluations compared: "
          f"{'identical' if bad == 0 else f'{bad} differences'}")
    sys.exit(0 if bad == 0 else 1)


if __name__ == "__main__":
    main()
