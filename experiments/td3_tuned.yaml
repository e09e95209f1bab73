# TD3 with the hyperparameters of the best trial (number 7, mean eval MSE
# 0.0009298 at episodes 275-300 over seeds 100 and 101) of the equal-budget search
#   valverl tune-hp experiments/tune/fair_td3_valve1.yaml --trials 24 --jobs 1 --out runs/tune/fair_td3_valve1
# (12 trials complete, 12 pruned). Tuned on valve 1; experiments/sweeps/tuned_comparison.yaml
# applies it unchanged to valves 2 and 3.
#   valverl train experiments/td3_tuned.yaml --seeds 0-4 --jobs 2 --out runs/td3_tuned
name: td3_tuned
seed: 0
episodes: 2500           # section V-C: 2500 episodes of 100 steps
checkpoint_every: 100
env:
  valve: valve1
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: td3
  hidden: [64, 64]      # section V: 2 hidden layers of 64 ReLU units
  gamma: 0.99           # section II-C
  actor_lr: 0.00031101674803162043  # tuned (paper: 1.0e-3)
  critic_lr: 0.0028913323385880447  # tuned (paper: 1.0e-3)
  tau: 0.021350279290452044  # tuned (paper: 0.005)
  batch_size: 256  # tuned (paper: 256)
  buffer_size: 250000   # the whole 2500 x 100-step budget
  learning_starts: 1500  # tuned (paper: 1000)
  updates_per_step: 1
  policy_delay: 2
  exploration_noise: 0.27628345881392774  # tuned (paper: 0.1)
  target_noise: 0.1289576721686505  # tuned (paper: 0.2)
  target_noise_clip: 0.5
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
