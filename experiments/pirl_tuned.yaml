# PI-RL with the hyperparameters of the best trial (number 10, mean eval MSE
# 0.0009456 at episodes 275-300 over seeds 100 and 101) of the equal-budget search
#   valverl tune-hp experiments/tune/fair_pirl_valve1.yaml --trials 24 --jobs 1 --out runs/tune/fair_pirl_valve1
# (11 trials complete, 13 pruned). Tuned on valve 1; experiments/sweeps/tuned_comparison.yaml
# applies it unchanged to valves 2 and 3.
#   valverl train experiments/pirl_tuned.yaml --seeds 0-4 --jobs 2 --out runs/pirl_tuned
name: pirl_tuned
seed: 0
episodes: 2500           # section V-C: 2500 episodes of 100 steps
checkpoint_every: 100
env:
  valve: valve1
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: pirl
  eta: 0.9982378387431934  # tuned (paper: 0.5)
  hidden: [64, 64]
  gamma: 0.99
  actor_lr: 0.0005907371073779236  # tuned (paper: 1.0e-3)
  critic_lr: 0.0002477921572270391  # tuned (paper: 1.0e-3)
  tau: 0.004008303873606823  # tuned (paper: 0.005)
  batch_size: 64  # tuned (paper: 256)
  buffer_size: 250000
  learning_starts: 1400  # tuned (paper: 1000)
  updates_per_step: 1
  policy_delay: 2
  exploration_noise: 0.15128096301689983  # tuned (paper: 0.1)
  target_noise: 0.2853492396835532  # tuned (paper: 0.2)
  target_noise_clip: 0.5
  zero_init_output: true   # starts exactly as the PI
guide:
  type: pi
  gains: preset         # the paper's published r0, r1 for this valve
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
