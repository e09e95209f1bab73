# TD3, the paper's PI-RL and PAG on SAC on the vehicle valves (supply observed), held-out
# seeds 10-19, 1000 episodes evaluated every 5 against each run's guide (TD3: the valve's PI):
# the other learners' rows of the held-out comparison (docs/safety.md), the same protocol as
# heldout_pirl_vehicle_supply.yaml and heldout_safe_vehicle_supply.yaml.
#   valverl sweep experiments/sweeps/heldout_learners_vehicle_supply.yaml --out runs/heldout_learners_vehicle_supply --jobs 2
#   valverl report --compare runs/heldout_learners_vehicle_supply runs/heldout_pirl_vehicle_supply runs/heldout_safe_vehicle_supply
name: heldout_learners_vehicle_supply
experiments: [../td3_valve1.yaml, ../pirl_paper_valve1.yaml, ../pag_sac_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [episodes=1000, eval.every=5, checkpoint_every=250, env.observe_supply=true]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
