# The sweep that benchmarks/sweep_scaling.sh runs four ways (1 and 2 workers, 1 and 2 MPI
# ranks): 4 training runs of the paper's settings at a tenth of the budget, and their evaluations.
name: sweep_scaling
experiments: [../experiments/td3_valve1.yaml, ../experiments/pirl_paper_valve1.yaml]
seeds: [0, 1]
set: [episodes=250, eval.every=50]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: control_noise_0.2, schedule: 5s, episodes: 10, seed: 2000, control_noise: 0.2}
