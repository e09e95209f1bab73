#!/usr/bin/env python3
"""The training phase of experiments/sweeps/paper_study_all.yaml on W workers, as list
scheduling: each run starts on the first free worker, in a given order, and takes its
budget over its learner's rate (steps per CPU second, e.g. from compare_learners.sh; at 2x:
two runs at once as fast as one alone). Prints when the last run ends in the manifest's
order, in valverl sweep's (by FLOP a step, longest first), in the order of the true times,
and the perfect split.
  benchmarks/sweep_order.py TD3 SAC CROSSQ PIRL_PAPER PIRL_SHIPPED PAG_SAC [--workers 2]
"""
import argparse
import heapq

# The sweep's experiments in manifest order, and the FLOP of one gradient step (MFLOP, the
# dense count of study/throughput.cpp at 2 x 64 and batch 256) that valverl sweep orders by.
LEARNERS = ["td3", "sac", "crossq", "pirl_paper", "pirl_shipped", "pag_sac"]
MFLOP = dict(td3=25.91, sac=36.25, crossq=34.48, pirl_paper=25.91, pirl_shipped=25.91,
             pag_sac=40.84)

p = argparse.ArgumentParser()
for name in LEARNERS:
    p.add_argument(name, type=float, help=f"{name}'s steps per CPU second")
p.add_argument("--workers", type=int, default=2)
p.add_argument("--runs", type=int, default=15, help="runs a learner (3 valves x 5 seeds)")
p.add_argument("--steps", type=int, default=250_000, help="steps a run (2500 x 100)")
a = p.parse_args()
rate = {n: getattr(a, n) for n in LEARNERS}
manifest = [n for n in LEARNERS for _ in range(a.runs)]


def makespan(order):
    free = [0.0] * a.workers
    for n in order:
        heapq.heappush(free, heapq.heappop(free) + a.steps / rate[n])
    return max(free)


total = sum(a.steps / rate[n] for n in manifest)
print(f"training {total:.0f} CPU-s; last run ends at: manifest order {makespan(manifest):.0f} s, "
      f"by FLOP (valverl sweep) {makespan(sorted(manifest, key=lambda n: -MFLOP[n])):.0f} s, "
      f"by true time {makespan(sorted(manifest, key=lambda n: -1 / rate[n])):.0f} s, "
      f"perfect split {total / a.workers:.0f} s")
