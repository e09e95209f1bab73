# valve2_benchlike: valve 2 of the paper made harder, within what real throttle bodies show:
# the file valve2.yaml with friction twice as heavy and far more variable, 10 ms
# more latency and twice the sensor noise; every other value, the paper's published numbers
# and PI gains included, is valve 2's. Why each value is realistic (with sources):
# docs/valve-model.md, "Bench-like valves". Not calibrated to the paper: it is a harder valve.
# Changed lines say what valve 2 has.
base: valve2.yaml  # valve 2; the keys below are what this one changes
name: valve2_benchlike
plant:
  coulomb_opening: 0.052  # Coulomb friction driven away from rest [N m] (valve2: 0.026)
  coulomb_closing: 0.086  # Coulomb friction returning to rest [N m] (valve2: 0.043)
  latency_s: 0.0292097  # sample-to-motor delay [s] (valve2: 0.0192097)
  sensor_noise: 0.006  # sensor noise std, normalised angle (valve2: 0.003)
  friction_trial_std: 0.5  # lognormal std of friction per episode (valve2: 0.2)
  friction_walk_std: 0.3  # stationary lognormal std of the within-episode friction walk (valve2: 0.1)
  friction_walk_time_s: 1  # correlation time of the friction walk [s] (valve2: 5)
