# The shipped PI-RL (runtime assurance with its guard, experiments/pirl_valve1.yaml) on the vehicle
# valves with the supply observed, on the selection seeds 0-4: the decision module's model takes
# the observed supply (its input is the effective voltage u s, agents/assurance.h), which is where
# that input form was chosen (docs/safety.md, "The vehicle valves: a model that sees the supply").
# The held-out measurement: heldout_guard_vehicle_supply.yaml (seeds 10-19), which nothing is chosen on.
#   valverl sweep experiments/sweeps/sel_supply_vehicle.yaml --out runs/sel_supply_vehicle --jobs 2
#   valverl stats runs/sel_supply_vehicle --no-oracle
name: sel_supply_vehicle
experiments: [../pirl_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [0, 1, 2, 3, 4]
set: [episodes=1000, eval.every=5, checkpoint_every=250, env.observe_supply=true]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
