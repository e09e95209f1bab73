# the paper's PI (eq. 1) run as an agent: the baseline on valve 3, with the paper's settings.
#   valverl train experiments/pi_valve3.yaml --seeds 0-4 --jobs 2 --out runs/paper
name: pi_valve3
seed: 0
episodes: 1           # section V-C: 2500 episodes of 100 steps
checkpoint_every: 100
env:
  valve: valve3
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: guide
guide:
  type: pi
  gains: preset
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
