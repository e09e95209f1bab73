# valve2_vehicle: valve 2 of the paper on a vehicle's supply: every
# value is valve2.yaml's except the motor supply, drawn per episode uniform in 6-16 V, the
# range ISO 16750-2 (Table 1, code A) sets for a 12 V system's components, instead of a fixed
# 12 V bench supply; it moves the motor's drive by -50 % / +33 %. The PI is tuned for this
# valve (the `pi:` block, from tools/pi_grid.py), not the paper's. docs/valve-model.md,
# "Vehicle-supply valves", gives the why and what TD3 and PI-RL do here.
base: valve2.yaml  # valve 2; the keys below are what this one changes
name: valve2_vehicle
pi: {r0: -1.1, r1: 0.5, tuned_by: "tools/pi_grid.py valve2_vehicle: k_i 0.6, k_p 0.5, best of 70 on 30 episodes of seed 7; eval MSE 0.00159 (paper PI 0.00272)"}
plant:
  supply_voltage: 11  # centre of the 6-16 V range [V] (valve2: 12, fixed)
  supply_spread: 0.454545  # episode supply uniform in 11 V x (1 +/- this) = 6-16 V (valve2: 0)
