# TD3 and the paper's PI-RL on the vehicle-supply valves (envs/valves/
# valveN_vehicle.yaml: the paper's valves on a 6-16 V supply drawn per episode, each with a PI
# tuned for it; docs/valve-model.md, "Vehicle-supply valves"). 3 valves x 5 seeds, 1000
# episodes evaluated every 5 from episode 0, then the tracking tests and the valves' PIs.
# The shipped (safe) PI-RL on the same valves is experiments/sweeps/vehicle_safe.yaml.
#   valverl sweep experiments/sweeps/vehicle_study.yaml --out runs/vehicle_study --jobs 2
#   valverl stats runs/vehicle_study --no-oracle
name: vehicle_study
experiments: [../td3_valve1.yaml, ../pirl_paper_valve1.yaml]
# td3_valveN.yaml and pirl_paper_valveN.yaml differ only in the valve: U and the PI preset
# come from the valve file.
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [0, 1, 2, 3, 4]
set: [episodes=1000, eval.every=5, checkpoint_every=250]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
