# PI-RL (section IV) as the paper has it: the PI plus a learned bounded perturbation on valve 3.
# The paper study (experiments/sweeps/paper_study.yaml) runs this one; the shipped PI-RL,
# experiments/pirl_valve3.yaml, adds the safety mechanisms (warm-up, Q-filter, trust region).
#   valverl train experiments/pirl_paper_valve3.yaml --seeds 0-4 --jobs 2 --out runs/paper
name: pirl_paper_valve3
seed: 0
episodes: 2500           # section V-C: 2500 episodes of 100 steps
checkpoint_every: 100
env:
  valve: valve3
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: pirl
  eta: 0.5              # section IV: S(U) of width eta |U| (0.4 valves 1-2, 0.3 valve 3)
  hidden: [64, 64]
  gamma: 0.99
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  tau: 0.005
  batch_size: 256
  buffer_size: 250000
  learning_starts: 1000
  updates_per_step: 1
  policy_delay: 2
  exploration_noise: 0.1   # std in half-widths of S(U)
  target_noise: 0.2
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
