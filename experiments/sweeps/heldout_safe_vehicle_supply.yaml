# The shipped PI-RL with runtime assurance (experiments/pirl_valve{1,2,3}.yaml, docs/safety.md
# "Runtime assurance") on held-out seeds 10-19, which nothing was chosen on (alpha comes from
# the bound; the other keys were chosen on seeds 0-4), evaluated every 5 episodes against its
# guide: the same protocol as heldout_pirl_vehicle_supply.yaml, the baseline.
#   valverl sweep experiments/sweeps/heldout_safe_vehicle_supply.yaml --out runs/heldout_safe_vehicle_supply --jobs 2
#   valverl stats runs/heldout_safe_vehicle_supply --no-oracle
# The module without its guard (agent.assurance.guard=0): the published runs; with it,
# heldout_guard_vehicle_supply.yaml.
name: heldout_safe_vehicle_supply
experiments: [../pirl_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [agent.assurance.guard=0, episodes=1000, eval.every=5, checkpoint_every=250, env.observe_supply=true]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_vehicle, valve2_vehicle, valve3_vehicle]
