# PI-RL on the two-input ARX plant of td3_arx_two_inputs.yaml (a throttle with a bypass): the
# guide is a PI on the throttle with the bypass held half open, which tracks only the
# references in [0.2, 0.6] (static gains 0.4 each: the throttle's whole range moves the output
# by 0.4 about the bypass's 0.2). The guided agent perturbs both channels around the guide's
# action, each within eta of its own range (section IV's S(U), channel by channel): the
# throttle within +-0.35 of the PI's duty, the bypass within 0.5 +- 0.35, so moving the bypass
# reaches the references in [0.1, 0.2) and (0.6, 0.7] the PI cannot.
#   valverl train experiments/pirl_arx_two_inputs.yaml --seeds 0-4 --jobs 2 --out runs/pirl_arx2
name: pirl_arx_two_inputs
seed: 0
episodes: 300
checkpoint_every: 100
env:
  type: arx
  preset: none          # a model of its own: a throttle (input 1) with a bypass (input 2)
  a: [0.8]              # y_t = 0.8 y_{t-1} + 0.05 u1_{t-1} + 0.03 u1_{t-2} + 0.08 u2_{t-1}
  b: [[0.05, 0.08],     # one row per lag, one column per input
      [0.03, 0.0]]
  c: 0.0
  output_min: 0.0       # the plate's stops
  output_max: 1.0
  sensor_noise: 0.003   # the valves' sensor
  control_min: 0.0      # the throttle's PWM duty
  control_max: 1.0
  input_min: [0.0]      # the bypass's duty
  input_max: [1.0]
  reference_min: 0.1
  reference_max: 0.7
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random       # the throttle at a random duty, the bypass at rest (closed)
agent:
  type: pirl            # the guided agent over td3, on both channels
  eta: 0.7              # one fraction for every channel: S(U_k) = guide_k +- 0.7 |U_k| / 2
  hidden: [64, 64]
  gamma: 0.99
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  tau: 0.005
  batch_size: 256
  buffer_size: 30000    # the whole 300 x 100-step budget
  learning_starts: 1000
  updates_per_step: 1
  policy_delay: 2
  exploration_noise: 0.1   # std in half-widths of each channel's S(U)
  target_noise: 0.2
  target_noise_clip: 0.5
  zero_init_output: true   # starts exactly as the guide
guide:                  # the PI on the throttle, designed on the throttle's ARX column (arx.a,
  type: pi              # arx.b1, arx.b2), the bypass held half open
  gains: design
  channel: control
  hold: [0.5]
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
