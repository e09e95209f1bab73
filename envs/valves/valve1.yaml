# Valve 1 of the paper (commercial reference 03L128063). First-cut parameters from the
# calibration study in shared/notes; recalibrated by `valverl calibrate` (see README).
name: valve1
control_min: 0.0
control_max: 0.8
paper: {pwm_max: 0.65, a: 0.78, b1: -0.18, b2: -0.23, r0: -2.28, r1: 1.83}
plant:
  spring_preload: 0.237
  spring_rise: 1.63
  spring_cubic: 0.30
  viscous: 0.080
  latency_s: 0.0198
  coulomb_opening: 0.025
  coulomb_closing: 0.050
  coulomb_growth: 0.99
