# A minute-long version of the paper's study, for trying the machinery:
#   valverl sweep experiments/sweeps/smoke.yaml --out runs/smoke --jobs 2
name: smoke
experiments: [../td3_valve1.yaml, ../pirl_paper_valve1.yaml, ../pirl_paper_valve3.yaml]
seeds: [0, 1]
set: [episodes=30, eval.every=10, eval.episodes=2]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 2, seed: 2000}
  - {name: output_noise_0.2, schedule: 5s, episodes: 2, seed: 2000, output_noise: 0.2}
controllers:
  types: [pi, oracle]
  valves: [valve1, valve3]
