#!/usr/bin/python3
"""Side-by-side table of several sweeps' `valverl stats DIR --no-oracle --json`
(docs/results.md, "A fair fight").

    valverl stats runs/paper_500 --no-oracle --json > paper.json
    valverl stats runs/tuned_comparison --no-oracle --json > tuned.json
    /usr/bin/python3 tools/compare_sweeps.py paper=paper.json tuned=tuned.json

One Markdown row per setting x agent x valve, every number read from the stats JSON (nothing is
computed here but the formatting): final eval MSE on the runs' eval references with its 95 %
bootstrap CI, the held-out tracking MSE (scenario `track5s`), the median episodes to the first
evaluation below the PI, the cumulative training cost to episodes 50 / 100 / 500 with CIs (the
PI's on the same training references in brackets), the episodes until the 10-episode mean
training cost is no more than the PI's, and the safety ratio (worst eval MSE / the
guide's on the same references; max and median over seeds, runs above the bound).
"""
import json
import sys

LABELS = {"pi": "PI", "td3": "TD3", "pirl": "PI-RL", "sac": "SAC", "crossq": "CrossQ", "pag_sac": "PAG (SAC)"}


def ci(mean, lo, hi, fmt):
    return f"{mean:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


def num(x, fmt):
    return "–" if x is None else f"{x:{fmt}}"  # None: never reached (e.g. never beat the PI)


def key(r):
    # Each row pools one seed set (selection, held-out, ...): a sweep that mixes them has a row per set.
    return (r["agent"], r.get("seed_set", ""), r["valve"])


def rows(setting, d):
    eff = {key(r): r for r in d["sample_efficiency"]}
    track = {key(r): r for r in d["final"] if r["scenario"] == "track5s"}
    cost = {key(r): r for r in d["cumulative_cost"]}
    safe = {key(r): r for r in d["safety"]}
    out = []
    for k in sorted(eff):
        e, t, c, s = eff[k], track.get(k), cost.get(k), safe.get(k)
        if c is None or s is None:
            continue
        agent, seed_set, valve = k
        f = e["final_eval_mse"]
        to = {p["episodes"]: p for p in c["to"]}
        costs = " | ".join(
            (ci(to[n]["mean"], *to[n]["ci"], ".0f") + f" ({to[n]['guide_mean']:.0f})")
            if n in to and to[n]["measured"] else "not measured" for n in (50, 100, 500))
        tr = ci(t["mean"], t["ci_lo"], t["ci_hi"], ".2e") if t else "–"
        g = c["episodes_to_guide_cost"]
        runs = len(c["seed_list"]) if "seed_list" in c else c["seeds"]
        to_guide = ("–" if g["median"] is None else f"{g['median']:.0f}") + f"; {g['runs_never']} of {runs}"
        label = LABELS.get(agent, agent) + (f" ({seed_set})" if seed_set else "")
        out.append(f"| {setting} | {label} | {valve} | "
                   f"{ci(f['mean'], f['ci_lo'], f['ci_hi'], '.2e')} | {tr} | "
                   f"{num(e['episodes_to_pi_median'], '.0f')} | {costs} | {to_guide} | "
                   f"{s['worst_ratio_max']:.1f} ({s['worst_ratio_median']:.1f}); "
                   f"{s['runs_exceeding_bound']} of {len(s['runs'])} |")
    return out


def main():
    print("| settings | agent | valve | final eval MSE [95 % CI] | tracking 5 s, held-out "
          "references [95 % CI] | episodes to beat the PI (median) | cumulative training cost "
          "to 50 [95 % CI] (PI) | to 100 | to 500 | episodes until the 10-episode mean training cost "
          "≤ the PI's (median; runs never) | worst eval MSE / PI's: max (median); runs "
          "above 1.2× |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for arg in sys.argv[1:]:
        setting, path = arg.split("=", 1)
        for r in rows(setting, json.load(open(path))):
            print(r)


if __name__ == "__main__":
    main()
