# Every learner at one budget: TD3, PI-RL, SAC, PAG on SAC and CrossQ on the 3 valves, 5 seeds,
# 300 single-reference episodes each (the paper's budget is 2500: paper_study.yaml), then the
# tracking evaluations of Fig. 4 (changes every 5 s and 2.5 s) next to the PI and the oracle.
# Every learner runs on its fast path (docs/speed.md: TD3 ~7,200 steps per CPU-second here,
# SAC ~4,800, CrossQ ~1,900); the paper's budget with every learner is paper_study_all.yaml.
#   valverl sweep experiments/sweeps/learners_300.yaml --out runs/learners_300 --jobs 2
#   valverl report runs/learners_300
name: learners_300
experiments:
  - ../td3_valve1.yaml
  - ../td3_valve2.yaml
  - ../td3_valve3.yaml
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
  - ../sac_valve1.yaml
  - ../sac_valve2.yaml
  - ../sac_valve3.yaml
  - ../pag_sac_valve1.yaml
  - ../pag_sac_valve2.yaml
  - ../pag_sac_valve3.yaml
  - ../crossq_valve1.yaml
  - ../crossq_valve2.yaml
  - ../crossq_valve3.yaml
seeds: [0, 1, 2, 3, 4]
set: [episodes=300, eval.every=10, checkpoint_every=100]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
controllers:
  types: [pi, oracle]
  valves: [valve1, valve2, valve3]
