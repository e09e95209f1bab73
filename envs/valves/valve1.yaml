# valve1: simulated valve of the paper (Daoudi et al.), calibrated by valverl 0.1.0 (2014df8).
# Reproduce: valverl calibrate --valve /tmp/firstcut/valve1.yaml --set stiction_ratio_stop=4.5 --search --out envs/valves/valve1.yaml --note 'starting point: the first-cut file from git show d496ae2:envs/valves/valve1.yaml > /tmp/firstcut/valve1.yaml'
# starting point: the first-cut file from git show d496ae2:envs/valves/valve1.yaml > /tmp/firstcut/valve1.yaml
# search over spring_rise,spring_cubic,viscous,latency_s on seeds 1001..1020: J 1.9620 -> 0.0000 in 100 evaluations
# Evaluation (seeds 1..5, PRBS 0.16 +/- 0.05): a 0.778+/-0.015, b1 -0.175+/-0.022, b2 -0.219+/-0.035; closing PWM 0.65; max gap 0.160; spread std 0.039.
# The model and the method: docs/valve-model.md.
name: valve1
control_min: 0
control_max: 0.8
paper: {pwm_max: 0.65, a: 0.78, b1: -0.18, b2: -0.23, r0: -2.28, r1: 1.83}
plant:
  supply_voltage: 12  # motor shield supply [V]
  inertia: 0.0021  # plate + rotor inertia at the plate shaft [kg m^2]
  torque_constant: 0.383  # Km = Kb at the plate shaft [N m/A]
  resistance: 1.5  # armature resistance at ambient temperature [ohm]
  inductance: 0.0015  # armature inductance [H]
  viscous: 0.0615114  # viscous friction B [N m s/rad]
  travel: 1.4  # angle between rest and driven stops [rad]
  spring_preload: 0.237  # spring torque at rest [N m]
  spring_rise: 1.44854  # spring torque added over the travel [N m]
  spring_cubic: 0.206408  # progressive (cubic) share of the spring
  coulomb_opening: 0.025  # Coulomb friction driven away from rest [N m]
  coulomb_closing: 0.05  # Coulomb friction returning to rest [N m]
  coulomb_growth: 0.99  # relative growth of friction over the travel
  stiction_ratio: 1.3  # static / Coulomb friction at rest
  stiction_ratio_stop: 4.5  # static / Coulomb friction at the driven stop
  latency_s: 0.0194384  # sample-to-motor delay [s]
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
