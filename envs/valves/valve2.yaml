# valve2: simulated valve of the paper (Daoudi et al.), calibrated by valverl 0.1.0 (2014df8).
# Reproduce: valverl calibrate --valve /tmp/firstcut/valve2.yaml --set stiction_ratio_stop=4.0 --search --out envs/valves/valve2.yaml --note 'starting point: the first-cut file from git show d496ae2:envs/valves/valve2.yaml > /tmp/firstcut/valve2.yaml'
# starting point: the first-cut file from git show d496ae2:envs/valves/valve2.yaml > /tmp/firstcut/valve2.yaml
# search over spring_rise,spring_cubic,viscous,latency_s on seeds 1001..1020: J 1.0388 -> 0.0001 in 80 evaluations
# Evaluation (seeds 1..5, PRBS 0.16 +/- 0.05): a 0.740+/-0.008, b1 -0.246+/-0.019, b2 -0.395+/-0.047; closing PWM 0.7; max gap 0.079; spread std 0.026.
# The model and the method: docs/valve-model.md.
name: valve2
control_min: 0
control_max: 0.8
paper: {pwm_max: 0.7, a: 0.74, b1: -0.25, b2: -0.41, r0: -1.31, r1: 1.01}
plant:
  supply_voltage: 12  # motor shield supply [V]
  inertia: 0.0021  # plate + rotor inertia at the plate shaft [kg m^2]
  torque_constant: 0.383  # Km = Kb at the plate shaft [N m/A]
  resistance: 1.5  # armature resistance at ambient temperature [ohm]
  inductance: 0.0015  # armature inductance [H]
  viscous: 0.00603805  # viscous friction B [N m s/rad]
  travel: 1.4  # angle between rest and driven stops [rad]
  spring_preload: 0.368  # spring torque at rest [N m]
  spring_rise: 1.54403  # spring torque added over the travel [N m]
  spring_cubic: 0.383633  # progressive (cubic) share of the spring
  coulomb_opening: 0.026  # Coulomb friction driven away from rest [N m]
  coulomb_closing: 0.043  # Coulomb friction returning to rest [N m]
  coulomb_growth: 0.71  # relative growth of friction over the travel
  stiction_ratio: 1.3  # static / Coulomb friction at rest
  stiction_ratio_stop: 4  # static / Coulomb friction at the driven stop
  latency_s: 0.0192097  # sample-to-motor delay [s]
  internal_dt: 0.001  # integration step [s] (must divide the 50 ms period)
  sensor_noise: 0.003  # sensor noise std, normalised angle
  sensor_levels: 1024  # sensor quantisation levels over [0, 1]
  friction_trial_std: 0.2  # lognormal std of friction per episode
  friction_walk_std: 0.1  # stationary lognormal std of the within-episode friction walk
  friction_walk_time_s: 5  # correlation time of the friction walk [s]
  temp_coefficient: 0.00393  # winding resistance temperature coefficient [1/K]
  thermal_capacity: 60  # winding heat capacity [J/K]
  thermal_resistance: 0.8  # winding to body thermal resistance [K/W]
  winding_temp_spread: 50  # episode start winding temperature above ambient, uniform in [0, this] [K]
