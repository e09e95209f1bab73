# The Q-filter PI-RL (pirl_qfilter_valve1.yaml, shipped before runtime assurance) on the vehicle
# valves, held-out seeds 10-19 (nothing was chosen on them), 1000 episodes evaluated every 5
# against its guide: the baseline of the safety work.
#   valverl sweep experiments/sweeps/heldout_pirl_vehicle.yaml --out runs/heldout_pirl_vehicle --jobs 2
#   valverl stats runs/heldout_pirl_vehicle --no-oracle
name: heldout_pirl_vehicle
experiments: [../pirl_qfilter_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [episodes=1000, eval.every=5, checkpoint_every=250]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
