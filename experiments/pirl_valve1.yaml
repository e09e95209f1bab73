# PI-RL, the shipped configuration, on valve 1: the paper's PI-RL plus issue 12's safety mechanisms,
# within 1.2x its PI at every evaluation (every 5 episodes) of 15 runs of 2500 episodes
# (valves 1-3 x seeds 0-4), within issue 12's episode-100 targets, and tracking as well as the
# paper's PI-RL at the end (README, "A safe PI-RL"). The paper's own: pirl_paper_valve1.yaml.
#   valverl train experiments/pirl_valve1.yaml --seeds 0-4 --jobs 2 --out runs/pirl
name: pirl_valve1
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
  critic_warmup: 2000      # 20 episodes of critic-only steps, acting as the PI plus noise
  q_filter: true           # act as the PI wherever the critics expect no gain from the perturbation
  trust_region:            # S(U) opens x2 after an evaluation below the PI, closes x1/4 after one above
    growth: 2
    shrink: 0.25
    initial: 0.05
    floor: 0.05            # never shut: every evaluation keeps testing the actor
guide:
  type: pi
  gains: preset         # the paper's published r0, r1 for this valve
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
