# TD3, the paper's PI-RL and PAG on SAC on the paper's valves, held-out seeds 10-14 (15-19: heldout_learners_paper_b.yaml), the paper's
# 2500 episodes evaluated every 5 against each run's guide (TD3: the valve's PI): the other
# learners' rows of the held-out comparison (docs/safety.md), the same protocol as
# heldout_pirl_paper.yaml and heldout_safe_paper.yaml.
#   valverl sweep experiments/sweeps/heldout_learners_paper_a.yaml --out runs/heldout_learners_paper_a --jobs 2
#   valverl report --compare runs/heldout_learners_paper_a runs/heldout_learners_paper_b runs/heldout_pirl_paper runs/heldout_guard_paper
name: heldout_learners_paper_a
experiments:
  - ../td3_valve1.yaml
  - ../td3_valve2.yaml
  - ../td3_valve3.yaml
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
  - ../pag_sac_valve1.yaml
  - ../pag_sac_valve2.yaml
  - ../pag_sac_valve3.yaml
seeds: [10, 11, 12, 13, 14]
set: [eval.every=5, checkpoint_every=500]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
