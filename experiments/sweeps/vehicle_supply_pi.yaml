# The Q-filter PI-RL (pirl_qfilter_valve1.yaml, shipped before runtime assurance) on the vehicle-
# supply valves with the supply observed and its PI supply-compensated (guide.supply_compensation:
# the PI's increment over the observed supply, so that its loop gain in volts is the nominal one):
# the fair guide on these valves. Same seeds, budget and evaluations as vehicle_supply.yaml, where
# the PI is not compensated.
#   valverl sweep experiments/sweeps/vehicle_supply_pi.yaml --out runs/vehicle_supply_pi --jobs 2
#   valverl stats runs/vehicle_supply_pi --no-oracle
name: vehicle_supply_pi
experiments: [../pirl_qfilter_valve1.yaml]
grid: {env.valve: [valve1_vehicle, valve2_vehicle, valve3_vehicle]}
seeds: [0, 1, 2, 3, 4]
set: [episodes=1000, eval.every=5, checkpoint_every=250, env.observe_supply=true,
      guide.supply_compensation=true, label=pirl_compensated]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
