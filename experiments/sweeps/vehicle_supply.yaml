# The vehicle-supply valves (envs/valves/valveN_vehicle.yaml: the paper's valves on a 6-16 V
# supply drawn per episode, each with its tuned PI) with the supply observed (env.observe_supply:
# a fifth observation entry, the episode's supply over 11 V, as an ECU's battery-voltage input
# gives it): TD3 and the Q-filter PI-RL (shipped before runtime assurance), 3 valves x 5 seeds,
# 1000 episodes evaluated every 5, then the tracking tests and the valves' PIs. The same without
# the supply observed: vehicle_study.yaml (TD3) and vehicle_safe.yaml (the Q-filter PI-RL).
#   valverl sweep experiments/sweeps/vehicle_supply.yaml --out runs/vehicle_supply --jobs 2
#   valverl stats runs/vehicle_supply --no-oracle
name: vehicle_supply
experiments: [../td3_valve1.yaml, ../pirl_qfilter_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [0, 1, 2, 3, 4]
set: [episodes=1000, eval.every=5, checkpoint_every=250, env.observe_supply=true]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
