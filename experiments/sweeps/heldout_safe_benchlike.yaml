# The shipped PI-RL with runtime assurance (experiments/pirl_valve{1,2,3}.yaml, docs/safety.md
# "Runtime assurance") on held-out seeds 10-19, which nothing was chosen on (alpha comes from
# the bound; the other keys were chosen on seeds 0-4), evaluated every 5 episodes against its
# guide: the same protocol as heldout_pirl_benchlike.yaml, the baseline.
#   valverl sweep experiments/sweeps/heldout_safe_benchlike.yaml --out runs/heldout_safe_benchlike --jobs 2
#   valverl stats runs/heldout_safe_benchlike --no-oracle
# With the guard (agent.assurance.guard: 6 in pirl_valve*.yaml since it was added; it holds 3 of
# the 60 paper and bench-like runs to the guide, the others unchanged): runs/heldout_guard_benchlike.
# The published runs/heldout_safe_benchlike were made before it (guard 0).
name: heldout_safe_benchlike
experiments: [../pirl_valve1.yaml]
grid: {env.valve: [valve1_benchlike, valve2_benchlike, valve3_benchlike]}
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [episodes=1000, eval.every=5, checkpoint_every=250]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_benchlike, valve2_benchlike, valve3_benchlike]
