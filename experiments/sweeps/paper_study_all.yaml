# The paper's study (section V) with every learner at the paper's budget: TD3, SAC, CrossQ,
# the paper's PI-RL, the shipped PI-RL and PAG on SAC (its beta ramp, x0.9 every 5,000 env
# steps, the reference's, takes beta from 1 to 0.005 over 2500 episodes of 100 steps) on the 3
# valves, 5 seeds, 2500 single-reference episodes each, then every trained policy, the PI and
# the oracle on the same references with changes every 5 s and 2.5 s (Fig. 4) and under noise
# (Fig. 3): the evaluations of paper_study.yaml, whose TD3 and PI-RL runs these are. docs/results.md
# "Every learner at the paper's budget" gives its predicted wall time from the bench rates.
#   valverl sweep experiments/sweeps/paper_study_all.yaml --out runs/paper_study_all --jobs 2
#   valverl report runs/paper_study_all
name: paper_study_all
experiments:
  - ../td3_valve1.yaml
  - ../td3_valve2.yaml
  - ../td3_valve3.yaml
  - ../sac_valve1.yaml
  - ../sac_valve2.yaml
  - ../sac_valve3.yaml
  - ../crossq_valve1.yaml
  - ../crossq_valve2.yaml
  - ../crossq_valve3.yaml
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
  - ../pirl_valve1.yaml      # the shipped PI-RL (runtime assurance), label pirl_assured
  - ../pirl_valve2.yaml
  - ../pirl_valve3.yaml
  - ../pag_sac_valve1.yaml
  - ../pag_sac_valve2.yaml
  - ../pag_sac_valve3.yaml
seeds: [0, 1, 2, 3, 4]
# Learning curves every 5 episodes, as paper_study.yaml.
set: [episodes=2500, eval.every=5]
# The evaluations of paper_study.yaml: both tracking schedules and the robustness ones (Fig. 3).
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
