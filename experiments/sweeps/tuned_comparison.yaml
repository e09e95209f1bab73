# The tuned side of the fair fight. Each agent's best trial of an
# equal-budget search on valve 1 (experiments/tune/fair_{td3,pirl}_valve1.yaml: 24 trials of
# 300 episodes, seeds 100 and 101), trained on the 3 valves x 5 seeds with the protocol of
# paper_500.yaml: 500 episodes, evaluated every 5 episodes from episode 0.
#   valverl sweep experiments/sweeps/tuned_comparison.yaml --out runs/tuned_comparison --jobs 1
#   valverl stats runs/tuned_comparison --no-oracle
#   valverl curves runs/tuned_comparison/runs
name: tuned_comparison
experiments: [../td3_tuned.yaml, ../pirl_tuned.yaml]
# The tuned values are valve 1's; on valves 2 and 3 they are applied unchanged (U and the PI's
# gains come from the valve file).
grid: {env.valve: [valve1, valve2, valve3]}
seeds: [0, 1, 2, 3, 4]
# The protocol of this fight: the search chose on seeds 100-101; 0-4 are the seeds nothing was chosen on.
selection_seeds: 100-101
held_out_seeds: 0-4
set: [episodes=500, eval.every=5, checkpoint_every=0, agent.kernels=native]
evaluations:   # references neither the tuning nor the eval table saw (the tuned configs were picked on eval.seed 1000)
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
controllers:
  types: [pi]
  valves: [valve1, valve2, valve3]
