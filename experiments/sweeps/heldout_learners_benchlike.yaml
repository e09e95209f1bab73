# TD3, the paper's PI-RL and PAG on SAC on the bench-like valves, held-out seeds 10-19, 1000
# episodes evaluated every 5 against each run's guide (TD3: the valve's PI): the other
# learners' rows of the held-out comparison (docs/safety.md), the same protocol as
# heldout_pirl_benchlike.yaml and heldout_safe_benchlike.yaml.
#   valverl sweep experiments/sweeps/heldout_learners_benchlike.yaml --out runs/heldout_learners_benchlike --jobs 2
#   valverl report --compare runs/heldout_learners_benchlike runs/heldout_pirl_benchlike runs/heldout_guard_benchlike
name: heldout_learners_benchlike
experiments: [../td3_valve1.yaml, ../pirl_paper_valve1.yaml, ../pag_sac_valve1.yaml]
grid: {env.valve: [valve1_benchlike, valve2_benchlike, valve3_benchlike]}
seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
set: [episodes=1000, eval.every=5, checkpoint_every=250]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1_benchlike, valve2_benchlike, valve3_benchlike]
