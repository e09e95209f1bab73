# PI-RL on valve 1: the TD3 space of td3_valve1.yaml plus PI-RL's own key, the width eta of the
# perturbation's set S(U) (section IV; the paper uses 0.5). Same budget as the TD3 search, so
# the two tuned agents can be compared on equal terms.
#   valverl tune-hp experiments/tune/pirl_valve1.yaml --trials 20 --jobs 1
name: pirl_valve1
experiment: ../pirl_paper_valve1.yaml
episodes: 200
chunk: 25
seeds: [0]
set: [eval.every=25, checkpoint_every=0]
objective: {metric: mse, direction: minimize, last: 2}
sampler: {type: tpe, seed: 0, n_startup_trials: 5}
pruner: {type: median, n_startup_trials: 3, n_warmup_steps: 50}
params:
  agent.eta: {type: float, low: 0.1, high: 1.0}
  agent.actor_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  agent.critic_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  agent.tau: {type: float, low: 0.001, high: 0.05, log: true}
  agent.batch_size: {type: categorical, choices: [64, 128, 256, 512]}
  agent.exploration_noise: {type: float, low: 0.02, high: 0.4}
  agent.target_noise: {type: float, low: 0.05, high: 0.4}
  agent.learning_starts: {type: int, low: 200, high: 2000, step: 100}
  agent.hidden: {type: categorical, choices: [[64, 64], [128, 128], [256, 256]]}
