# The paper's settings side of the fair fight. TD3 and PI-RL as the paper
# sets them (td3_valveN.yaml, pirl_paper_valveN.yaml) on the 3 valves x 5 seeds, 500 episodes,
# evaluated every 5 episodes from episode 0 (the safety ratio and "episodes to beat the PI"
# need that grid). tuned_comparison.yaml is the same protocol with each agent's tuned config.
#   valverl sweep experiments/sweeps/paper_500.yaml --out runs/paper_500 --jobs 1
#   valverl stats runs/paper_500 --no-oracle     # final MSE, episodes to the PI, cumulative cost, safety
#   valverl curves runs/paper_500/runs
name: paper_500
experiments:
  - ../td3_valve1.yaml
  - ../td3_valve2.yaml
  - ../td3_valve3.yaml
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
seeds: [0, 1, 2, 3, 4]
set: [episodes=500, eval.every=5, checkpoint_every=0, agent.kernels=native]
evaluations:   # references neither the tuning nor the eval table saw (the tuned configs were picked on eval.seed 1000)
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1, valve2, valve3]
