# The Q-filter PI-RL (pirl_qfilter_valve1.yaml, shipped before runtime assurance) on the
# vehicle-supply valves (envs/valves/valveN_vehicle.yaml: the paper's valves on a 6-16 V supply drawn per
# episode, each with a PI tuned for it; docs/valve-model.md, "Vehicle-supply valves"). 3 valves x
# 5 seeds, 1000 episodes evaluated every 5 from episode 0, then the tracking tests and the valves'
# PIs. TD3 and the paper's PI-RL on the same valves: experiments/sweeps/vehicle_study.yaml.
#   valverl sweep experiments/sweeps/vehicle_safe.yaml --out runs/vehicle_safe --jobs 2
#   valverl stats runs/vehicle_safe --no-oracle
name: vehicle_safe
experiments: [../pirl_qfilter_valve1.yaml]
# pirl_qfilter_valveN.yaml differs only in the valve: U and the PI preset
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
