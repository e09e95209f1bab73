# The Q-filter PI-RL (experiments/pirl_qfilter_valve{1,2,3}.yaml, shipped before runtime
# assurance) on held-out seeds 10-19, which nothing was chosen on (its configuration was chosen on
# seeds 0-4), at the paper's budget of 2500 episodes, evaluated every 5 episodes against its
# guide: the baseline of the safety work.
#   valverl sweep experiments/sweeps/heldout_pirl_paper.yaml --out runs/heldout_pirl_paper --jobs 2
#   valverl stats runs/heldout_pirl_paper --no-oracle
name: heldout_pirl_paper
experiments:
  - ../pirl_qfilter_valve1.yaml
  - ../pirl_qfilter_valve2.yaml
  - ../pirl_qfilter_valve3.yaml
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [eval.every=5, checkpoint_every=500]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
