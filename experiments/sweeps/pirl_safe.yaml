# The Q-filter PI-RL, experiments/pirl_qfilter_valve{1,2,3}.yaml, the shipped configuration before
# runtime assurance (critic warm-up 2000, Q-filter, reopening trust region) at the paper's budget,
# 3 valves x 5 seeds, 2500 episodes evaluated every 5 from episode 0, then the tracking tests.
# Compare with the paper study's PI-RL and TD3 (README, Results).
#   valverl sweep experiments/sweeps/pirl_safe.yaml --out runs/pirl_safe --jobs 2
#   valverl stats runs/pirl_safe --no-oracle
name: pirl_safe
experiments:
  - ../pirl_qfilter_valve1.yaml
  - ../pirl_qfilter_valve2.yaml
  - ../pirl_qfilter_valve3.yaml
seeds: [0, 1, 2, 3, 4]
set: [eval.every=5, checkpoint_every=500]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
