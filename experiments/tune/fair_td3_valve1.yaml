# Issue 12, item 6 (a fair fight): TD3's half of an equal-budget tuning of TD3 and PI-RL on
# valve 1. The space is td3_valve1.yaml's (the RL Zoo's TD3 sampler, narrowed to this task)
# with the network fixed at the paper's 2 x 64 (section V, both agents) and batches up to 256:
# 128 x 128 with batch 512 costs ~8x the CPU of the paper's network, which the comparison's
# 30 runs per agent could not afford on this machine. The budget (trials, episodes, seeds,
# pruner) is fair_pirl_valve1.yaml's to the key.
#   valverl tune-hp experiments/tune/fair_td3_valve1.yaml --trials 24 --jobs 1 --out runs/tune/fair_td3_valve1
# The tuning seeds (100, 101) are not the comparison's training seeds (0-4,
# experiments/sweeps/tuned_comparison.yaml), so the tuned configs are not scored on the runs
# they were picked from. The evaluation references (eval.seed 1000) are the comparison's.
name: fair_td3_valve1
experiment: ../td3_valve1.yaml   # the paper's settings are the defaults every trial starts from
episodes: 300                    # a trial's budget: both agents beat the PI within ~20 episodes
chunk: 50                        # the pruner sees the eval table every 50 episodes
seeds: [100, 101]                # two seeds: one seed's final MSE varies by ~25 % between seeds
set: [eval.every=25, checkpoint_every=0, agent.kernels=native]
objective: {metric: mse, direction: minimize, last: 2}   # mean eval MSE at episodes 275 and 300
sampler: {type: tpe, seed: 0, n_startup_trials: 5}
pruner: {type: median, n_startup_trials: 3, n_warmup_steps: 100}   # 50 pruned 14 of 20 TD3, 17 of 20 PI-RL trials at their first report
params:
  agent.actor_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  agent.critic_lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  agent.tau: {type: float, low: 0.001, high: 0.05, log: true}
  agent.batch_size: {type: categorical, choices: [64, 128, 256]}
  agent.exploration_noise: {type: float, low: 0.02, high: 0.4}
  agent.target_noise: {type: float, low: 0.05, high: 0.4}
  agent.learning_starts: {type: int, low: 200, high: 2000, step: 100}
