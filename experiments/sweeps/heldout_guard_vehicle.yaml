# The shipped PI-RL with runtime assurance and its guard (experiments/pirl_valve1.yaml,
# docs/safety.md "The guard") on the vehicle valves, supply unobserved, held-out seeds 10-19; the guard's
# statistic and threshold were chosen on seeds 0-4 (sel_safe_vehicle.yaml and the calibration of
# every valve set's seeds 0-4), nothing on these. heldout_safe_vehicle.yaml is the module without it.
#   valverl sweep experiments/sweeps/heldout_guard_vehicle.yaml --out runs/heldout_guard_vehicle --jobs 2
#   valverl stats runs/heldout_guard_vehicle --no-oracle
name: heldout_guard_vehicle
experiments: [../pirl_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [episodes=1000, eval.every=5, checkpoint_every=250]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
