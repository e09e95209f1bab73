# Runtime assurance with kappa per operating region on the vehicle valves, the supply observed,
# the selection seeds 0-4, with the shipped configuration's guard (as sel_supply_vehicle.yaml,
# the one kappa, on the same seeds: run it with --set agent.assurance.region_step=0 --set
# agent.assurance.region_reference=0 for the same binary's peer). The held-out measurement:
# heldout_guard_vehicle_supply.yaml (seeds 10-19, the shipped configuration).
#   valverl sweep experiments/sweeps/sel_region_vehicle_supply.yaml --out runs/sel_region_vehicle_supply --jobs 2
#   valverl stats runs/sel_region_vehicle_supply --no-oracle
name: sel_region_vehicle_supply
experiments: [../pirl_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [0, 1, 2, 3, 4]
set: [episodes=1000, eval.every=5, checkpoint_every=250, env.observe_supply=true, agent.assurance.region_step=0.1, agent.assurance.region_reference=0.7]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
