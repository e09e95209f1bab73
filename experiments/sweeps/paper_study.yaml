# The paper's whole study (section V) on the simulated valves:
#   valverl sweep experiments/sweeps/paper_study.yaml --out runs/paper_study --jobs 2
#   valverl report runs/paper_study
# Training: TD3 and PI-RL on the 3 valves, 5 seeds, 2500 single-reference episodes each
# (the learning curves of Fig. 5). Every trained policy, the PI and the oracle are then
# evaluated on the same references: tracking with changes every 5 s and 2.5 s (Fig. 4), and
# under output and control noise at several std levels including 0.2 (Fig. 3).
name: paper_study
experiments:
  - ../td3_valve1.yaml
  - ../td3_valve2.yaml
  - ../td3_valve3.yaml
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
seeds: [0, 1, 2, 3, 4]
# The learning curves are evaluated every 5 episodes (not the experiments' 25): the agents beat
# the PI within the first tens of episodes, and a coarser grid would hide which one is faster.
# 500 evaluations of 10 episodes cost about 1 s of a 2-minute run.
set: [eval.every=5]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
  - {name: output_noise_0.05, schedule: 5s, episodes: 10, seed: 2000, output_noise: 0.05}
  - {name: output_noise_0.1, schedule: 5s, episodes: 10, seed: 2000, output_noise: 0.1}
  - {name: output_noise_0.2, schedule: 5s, episodes: 10, seed: 2000, output_noise: 0.2}
  - {name: control_noise_0.05, schedule: 5s, episodes: 10, seed: 2000, control_noise: 0.05}
  - {name: control_noise_0.1, schedule: 5s, episodes: 10, seed: 2000, control_noise: 0.1}
  - {name: control_noise_0.2, schedule: 5s, episodes: 10, seed: 2000, control_noise: 0.2}
controllers:
  types: [pi, oracle]
  valves: [valve1, valve2, valve3]
