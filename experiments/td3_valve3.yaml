# TD3 (section III-B) on valve 3, with the paper's settings.
#   valverl train experiments/td3_valve3.yaml --seeds 0-4 --jobs 2 --out runs/paper
name: td3_valve3
seed: 0
episodes: 2500           # section V-C: 2500 episodes of 100 steps
checkpoint_every: 100
env:
  valve: valve3
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: td3
  hidden: [64, 64]      # section V: 2 hidden layers of 64 ReLU units
  gamma: 0.99           # section II-C
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  tau: 0.005
  batch_size: 256
  buffer_size: 250000   # the whole 2500 x 100-step budget
  learning_starts: 1000
  updates_per_step: 1
  policy_delay: 2
  exploration_noise: 0.1   # std in half-widths of U
  target_noise: 0.2
  target_noise_clip: 0.5
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
