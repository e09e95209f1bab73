# CrossQ on a two-input ARX plant: a throttle with a bypass, the second input needed to reach
# the upper references (see env). The actor outputs one action per input channel (|A| = 2),
# the critics take [x, u] (obs + 2 inputs); its target entropy is -|A| = -2. The bar is a PI
# acting on the throttle alone (guide:), which cannot reach references above 0.4.
#   valverl train experiments/crossq_arx_two_inputs.yaml --seeds 0-4 --jobs 2 --out runs/arx2
name: crossq_arx_two_inputs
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
  # Static gains 0.4 each: the throttle alone reaches 0.4, throttle and bypass together 0.8,
  # so a controller of the throttle alone cannot track the references above 0.4.
  reference_min: 0.1
  reference_max: 0.7
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random       # the throttle at a random duty, the bypass at rest (closed)
agent:
  type: crossq          # backend auto: the fast kernels, sized from the spec
  network: {type: batch_renorm_mlp, hidden: [64, 64]}
  gamma: 0.99
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  alpha_lr: 1.0e-3
  adam_beta1: 0.5       # CrossQ, section 4
  policy_delay: 3
  batch_size: 256
  buffer_size: 30000    # the whole 300 x 100-step budget
  learning_starts: 1000
  updates_per_step: 1
  initial_alpha: 0.01   # as crossq_valve1.yaml
  autotune: true        # target_entropy: its default, -|A| = -2
guide:                  # the bar, recorded as the guide's evaluation: the PI on the throttle,
  type: pi              # placed on its ARX column (arx.a, arx.b1, arx.b2 of input 1), the bypass
  gains: design         # held closed
  channel: control
  hold: [0.0]
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
