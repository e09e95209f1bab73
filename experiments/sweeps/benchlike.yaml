# TD3 against the paper's PI on the bench-like valves (docs/valve-model.md,
# "Bench-like valves"). The measure is the first evaluation episode at which a run's
# evaluation MSE beats the PI's on the same references, median over seeds:
#   valverl sweep experiments/sweeps/benchlike.yaml --out runs/benchlike --jobs 2
#   valverl curves runs/benchlike/runs --json
name: benchlike
experiments: [../td3_valve1.yaml, ../pi_valve1.yaml]
# td3_valveN.yaml and pi_valveN.yaml differ only in the valve: U comes from the valve file.
grid: {env.valve: [valve1_benchlike, valve2_benchlike, valve3_benchlike]}
seeds: [0, 1, 2]
set: [episodes=300, eval.every=25, checkpoint_every=50]
