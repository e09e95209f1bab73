# The shipped PI-RL with runtime assurance (experiments/pirl_valve{1,2,3}.yaml, docs/safety.md
# "Runtime assurance") on held-out seeds 10-19, which nothing was chosen on (alpha comes from
# the bound; the other keys were chosen on seeds 0-4), evaluated every 5 episodes against its
# guide: the same protocol as heldout_pirl_paper.yaml, the baseline.
#   valverl sweep experiments/sweeps/heldout_safe_paper.yaml --out runs/heldout_safe_paper --jobs 2
#   valverl stats runs/heldout_safe_paper --no-oracle
# With the guard (agent.assurance.guard: 6 in pirl_valve*.yaml since it was added; it holds 3 of
# the 60 paper and bench-like runs to the guide, the others unchanged): runs/heldout_guard_paper.
# The published runs/heldout_safe_paper were made before it (guard 0).
name: heldout_safe_paper
experiments:
  - ../pirl_valve1.yaml
  - ../pirl_valve2.yaml
  - ../pirl_valve3.yaml
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [eval.every=5, checkpoint_every=500]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
