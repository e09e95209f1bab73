# Issue 12, item 6 (a fair fight): PI-RL's half of an equal-budget tuning of TD3 and PI-RL on
# valve 1. The same seven keys and ranges as fair_td3_valve1.yaml (network fixed at 2 x 64)
# plus PI-RL's own
# hyperparameter, the width eta of S(U) (section IV; the paper's 0.5). exploration_noise and
# target_noise are in half-widths of each agent's own action set (U for TD3, S(U) for PI-RL),
# so the same range is the same fraction of what each agent searches. Same budget to the key.
#   valverl tune-hp experiments/tune/fair_pirl_valve1.yaml --trials 24 --jobs 1 --out runs/tune/fair_pirl_valve1
name: fair_pirl_valve1
experiment: ../pirl_paper_valve1.yaml
episodes: 300
chunk: 50
seeds: [100, 101]
set: [eval.every=25, checkpoint_every=0, agent.kernels=native]
objective: {metric: mse, direction: minimize, last: 2}
sampler: {type: tpe, seed: 0, n_startup_trials: 5}
pruner: {type: median, n_startup_trials: 3, n_warmup_steps: 100}
params:
  agent.eta: {type: float, low: 0.1, high: 1.0}
  agent.actor_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  agent.critic_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  agent.tau: {type: float, low: 0.001, high: 0.05, log: true}
  agent.batch_size: {type: categorical, choices: [64, 128, 256]}
  agent.exploration_noise: {type: float, low: 0.02, high: 0.4}
  agent.target_noise: {type: float, low: 0.05, high: 0.4}
  agent.learning_starts: {type: int, low: 200, high: 2000, step: 100}
