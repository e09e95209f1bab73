# The shipped PI-RL with runtime assurance on the vehicle valves, the supply unobserved, on the selection
# seeds 0-4, without its guard (agent.assurance.guard=0): where the guard was chosen (docs/safety.md,
# "The guard").
# The held-out measurement: heldout_guard_vehicle.yaml (seeds 10-19, with the guard; without it
# heldout_safe_vehicle.yaml), which nothing is chosen on.
#   valverl sweep experiments/sweeps/sel_safe_vehicle.yaml --out runs/sel_safe_vehicle --jobs 2
#   valverl stats runs/sel_safe_vehicle --no-oracle
name: sel_safe_vehicle
experiments: [../pirl_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [0, 1, 2, 3, 4]
set: [agent.assurance.guard=0, episodes=1000, eval.every=5, checkpoint_every=250]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
