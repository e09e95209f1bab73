# valve3_benchlike: valve 3 of the paper made harder, within what real throttle bodies show:
# the file valve3.yaml with friction twice as heavy and far more variable, 10 ms
# more latency and twice the sensor noise; every other value, the paper's published numbers
# and PI gains included, is valve 3's. Why each value is realistic (with sources):
# docs/valve-model.md, "Bench-like valves". Not calibrated to the paper: it is a harder valve.
# Changed lines say what valve 3 has.
base: valve3.yaml  # valve 3; the keys below are what this one changes
name: valve3_benchlike
plant:
  coulomb_opening: 0.07  # Coulomb friction driven away from rest [N m] (valve3: 0.035)
  coulomb_closing: 0.04  # Coulomb friction returning to rest [N m] (valve3: 0.02)
  latency_s: 0.0368923  # sample-to-motor delay [s] (valve3: 0.0268923)
  sensor_noise: 0.006  # sensor noise std, normalised angle (valve3: 0.003)
  friction_trial_std: 0.5  # lognormal std of friction per episode (valve3: 0.2)
  friction_walk_std: 0.3  # stationary lognormal std of the within-episode friction walk (valve3: 0.1)
  friction_walk_time_s: 1  # correlation time of the friction walk [s] (valve3: 5)
