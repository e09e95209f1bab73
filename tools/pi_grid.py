#!/usr/bin/python3
"""The best PI of eq. 1 for a valve, by grid search on the simulator (docs/valves.md).

    /usr/bin/python3 tools/pi_grid.py VALVE [--valverl build/experiments/valverl]
        [--seed 7] [--episodes 30] [--json]

The paper's PI gains belong to the paper's valves; a harder valve gets its own PI before a
learner is measured against it. `valverl tune` places poles on an identified ARX model, which
on these valves gives a PI far slower than the paper's; this searches the gains instead, the
way one tunes a PI on a bench: every (k_i, k_p) of the grid below is run by `valverl eval` on
the valve (the `random` schedule: one reference per 5 s episode from a random start, the
training task), and the lowest MSE wins. In eq. 1's terms, with e = alpha_ref - alpha,
u_t = u_{t-1} + r0 e_t + r1 e_{t-1} = u_{t-1} + (r0 + r1) e_t - r1 (e_t - e_{t-1}), so
k_i = -(r0 + r1), k_p = r1 (the paper's valve 1: k_i 0.45, k_p 1.83).

The search's references (seed 7 by default) are not the runs' evaluation references (seed
1000) nor the tracking tests' (seed 2000), so the PI is not fitted to what it is judged on.
The winner is reported on both, beside the valve's preset PI (`gains: preset`: the paper's
unless the valve file has a `pi:` block).
"""
import argparse
import json
import subprocess

KI = [0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.3]
KP = [0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0]


def mse(valverl, valve, seed, episodes, gains=None, schedule="random"):
    cmd = [valverl, "eval", "--valve", valve, "--episodes", str(episodes), "--seed", str(seed),
           "--schedule", schedule, "--json"]
    if gains is not None:
        cmd += [f"--r0={gains[0]}", f"--r1={gains[1]}"]
    return json.loads(subprocess.check_output(cmd))["mse"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("valve", help="a valve name or parameter file")
    ap.add_argument("--valverl", default="build/experiments/valverl")
    ap.add_argument("--seed", type=int, default=7, help="the search's references")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    grid = []
    for ki in KI:
        for kp in KP:
            r0, r1 = -ki - kp, kp
            grid.append((mse(a.valverl, a.valve, a.seed, a.episodes, (r0, r1)), ki, kp, r0, r1))
    best = min(grid)
    _, ki, kp, r0, r1 = best
    out = {
        "valve": a.valve, "search_seed": a.seed, "search_episodes": a.episodes,
        "ki": ki, "kp": kp, "r0": r0, "r1": r1, "search_mse": best[0],
        "edge_of_grid": ki in (KI[0], KI[-1]) or kp in (KP[0], KP[-1]),
        "eval_mse": mse(a.valverl, a.valve, 1000, 10, (r0, r1)),
        "eval_mse_preset_pi": mse(a.valverl, a.valve, 1000, 10),
        "track5s_mse": mse(a.valverl, a.valve, 2000, 10, (r0, r1), "5s"),
        "track5s_mse_preset_pi": mse(a.valverl, a.valve, 2000, 10, None, "5s"),
    }
    if a.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{a.valve}: k_i {ki}, k_p {kp} -> r0 {r0:.4f}, r1 {r1:.4f}"
          f"{'  (at the edge of the grid)' if out['edge_of_grid'] else ''}")
    print(f"  search MSE {best[0]:.5f} (seed {a.seed}, {a.episodes} episodes)")
    print(f"  eval references (seed 1000 x 10): {out['eval_mse']:.5f}, the valve's preset PI "
          f"{out['eval_mse_preset_pi']:.5f}")
    print(f"  5 s tracking (seed 2000 x 10): {out['track5s_mse']:.5f}, the valve's preset PI "
          f"{out['track5s_mse_preset_pi']:.5f}")


if __name__ == "__main__":
    main()
