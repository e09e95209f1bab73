# Measures the per-evaluation start-up: `valverl sweep benchmarks/eval_startup.yaml --out DIR
# --jobs 1 [--exec-evals]` under /usr/bin/time, with and without the flag (docs/speed.md).
# The PI on valves 1-3 under the 8 scenarios of 1 episode (the paper study's
# evaluation jobs, shortened so that the start-up dominates).
name: evals
seeds: [0]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 1, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 1, seed: 2000}
  - {name: output_noise_0.05, schedule: 5s, episodes: 1, seed: 2000, output_noise: 0.05}
  - {name: output_noise_0.1, schedule: 5s, episodes: 1, seed: 2000, output_noise: 0.1}
  - {name: output_noise_0.2, schedule: 5s, episodes: 1, seed: 2000, output_noise: 0.2}
  - {name: control_noise_0.05, schedule: 5s, episodes: 1, seed: 2000, control_noise: 0.05}
  - {name: control_noise_0.1, schedule: 5s, episodes: 1, seed: 2000, control_noise: 0.1}
  - {name: control_noise_0.2, schedule: 5s, episodes: 1, seed: 2000, control_noise: 0.2}
controllers:
  types: [pi]
  valves: [valve1, valve2, valve3]
