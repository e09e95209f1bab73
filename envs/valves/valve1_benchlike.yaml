# valve1_benchlike: valve 1 of the paper made harder, within what real throttle bodies show:
# the file valve1.yaml with friction twice as heavy and far more variable, 10 ms
# more latency and twice the sensor noise; every other value, the paper's published numbers
# and PI gains included, is valve 1's. Why each value is realistic (with sources):
# docs/valve-model.md, "Bench-like valves". Not calibrated to the paper: it is a harder valve.
# Changed lines say what valve 1 has.
base: valve1.yaml  # valve 1; the keys below are what this one changes
name: valve1_benchlike
plant:
  coulomb_opening: 0.05  # Coulomb friction driven away from rest [N m] (valve1: 0.025)
  coulomb_closing: 0.1  # Coulomb friction returning to rest [N m] (valve1: 0.05)
  latency_s: 0.0294384  # sample-to-motor delay [s] (valve1: 0.0194384)
  sensor_noise: 0.006  # sensor noise std, normalised angle (valve1: 0.003)
  friction_trial_std: 0.5  # lognormal std of friction per episode (valve1: 0.2)
  friction_walk_std: 0.3  # stationary lognormal std of the within-episode friction walk (valve1: 0.1)
  friction_walk_time_s: 1  # correlation time of the friction walk [s] (valve1: 5)
