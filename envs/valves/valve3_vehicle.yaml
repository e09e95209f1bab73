# valve3_vehicle: valve 3 of the paper on a vehicle's supply: every
# value is valve3.yaml's except the motor supply, drawn per episode uniform in 6-16 V, the
# range ISO 16750-2 (Table 1, code A) sets for a 12 V system's components, instead of a fixed
# 12 V bench supply; it moves the motor's drive by -50 % / +33 %. The PI is tuned for this
# valve (the `pi:` block, from tools/pi_grid.py), not the paper's. docs/valve-model.md,
# "Vehicle-supply valves", gives the why and what TD3 and PI-RL do here.
base: valve3.yaml  # valve 3; the keys below are what this one changes
name: valve3_vehicle
pi: {r0: -2.5, r1: 1.5, tuned_by: "tools/pi_grid.py valve3_vehicle: k_i 1, k_p 1.5, best of 70 on 30 episodes of seed 7; eval MSE 0.00178 (paper PI 0.00291)"}
plant:
  supply_voltage: 11  # centre of the 6-16 V range [V] (valve3: 12, fixed)
  supply_spread: 0.454545  # episode supply uniform in 11 V x (1 +/- this) = 6-16 V (valve3: 0)
