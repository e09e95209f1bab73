# Valve 2 of the paper. First-cut parameters; see valve1.yaml.
name: valve2
control_min: 0.0
control_max: 0.8
paper: {pwm_max: 0.70, a: 0.74, b1: -0.25, b2: -0.41, r0: -1.31, r1: 1.01}
plant:
  spring_preload: 0.368
  spring_rise: 1.66
  spring_cubic: 0.42
  viscous: 0.013
  latency_s: 0.0193
  coulomb_opening: 0.026
  coulomb_closing: 0.043
  coulomb_growth: 0.71
