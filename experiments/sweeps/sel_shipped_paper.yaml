# The shipped PI-RL (experiments/pirl_valve{1,2,3}.yaml) on the selection seeds 0-4 at the paper's
# 2500 episodes, evaluated every 5 episodes against its guide, with the held-out sweeps' final
# tracking evaluations: what the evaluation's budget (docs/safety.md, "The evaluation's budget")
# was chosen on. Nothing is reported from it as held-out.
#   valverl sweep experiments/sweeps/sel_shipped_paper.yaml --out runs/sel_shipped_paper --jobs 2
#   valverl stats runs/sel_shipped_paper --no-oracle
name: sel_shipped_paper
experiments:
  - ../pirl_valve1.yaml
  - ../pirl_valve2.yaml
  - ../pirl_valve3.yaml
seeds: [0, 1, 2, 3, 4]
set: [eval.every=5, checkpoint_every=500]
evaluations:
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
