# Valve 3 of the paper. First-cut parameters; see valve1.yaml.
name: valve3
control_min: 0.0
control_max: 0.6
paper: {pwm_max: 0.45, a: 0.83, b1: -0.11, b2: -0.23, r0: -2.33, r1: 1.96}
plant:
  spring_preload: 0.092
  spring_rise: 1.11
  spring_cubic: 0.51
  viscous: 0.102
  latency_s: 0.0265
  coulomb_opening: 0.047
  coulomb_closing: 0.027
  coulomb_growth: 0.92
