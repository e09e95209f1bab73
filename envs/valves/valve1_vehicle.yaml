# valve1_vehicle: valve 1 of the paper on a vehicle's supply (issue 12, part 5): every
# value is valve1.yaml's except the motor supply, drawn per episode uniform in 6-16 V, the
# range ISO 16750-2 (Table 1, code A) sets for a 12 V system's components, instead of a fixed
# 12 V bench supply; it moves the motor's drive by -50 % / +33 %. The PI is tuned for this
# valve (the `pi:` block, from tools/pi_grid.py), not the paper's. docs/valve-model.md,
# "Vehicle-supply valves", gives the why and what TD3 and PI-RL do here.
name: valve1_vehicle
control_min: 0
control_max: 0.8
paper: {pwm_max: 0.65, a: 0.78, b1: -0.18, b2: -0.23, r0: -2.28, r1: 1.83}
pi: {r0: -2.3, r1: 1.5, tuned_by: "tools/pi_grid.py valve1_vehicle: k_i 0.8, k_p 1.5, best of 70 on 30 episodes of seed 7; eval MSE 0.00116 (paper PI 0.00233)"}
plant:
  supply_voltage: 11  # centre of the 6-16 V range [V] (valve1: 12, fixed)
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
  supply_spread: 0.454545  # episode supply uniform in 11 V x (1 +/- this) = 6-16 V (valve1: 0)
