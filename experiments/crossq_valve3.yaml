# CrossQ (Bhatt et al., ICLR 2024; SB3-contrib's CrossQ) on valve 3: SAC without target
# networks, batch-renormalised actor and critics, one joint critic pass over (x, u) and
# (x', u'); the paper's budget and evaluation, as td3_valve3.yaml and sac_valve3.yaml.
#   valverl train experiments/crossq_valve3.yaml --seeds 0-4 --jobs 2 --out runs/paper
name: crossq_valve3
seed: 0
episodes: 2500           # section V-C: 2500 episodes of 100 steps
checkpoint_every: 100
env:
  valve: valve3
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: crossq
  network: {type: batch_renorm_mlp, hidden: [64, 64]}  # actor and critics: the paper's 2 x 64
                        # (section V), CPU-sized (SB3-contrib's critics: 1024 x 1024)
  gamma: 0.99           # section II-C
  actor_lr: 1.0e-3      # SB3-contrib's defaults
  critic_lr: 1.0e-3
  alpha_lr: 1.0e-3
  adam_beta1: 0.5       # CrossQ, section 4
  policy_delay: 3
  batch_size: 256
  buffer_size: 250000   # the whole 2500 x 100-step budget
  learning_starts: 1000 # as TD3 and SAC here
  updates_per_step: 1
  initial_alpha: 0.01   # as sac_valveN.yaml: the costs are 0.01-0.1 a step
  autotune: true
  target_entropy: -1.0  # -|A|
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
