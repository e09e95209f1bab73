# Runtime assurance with kappa per operating region (docs/safety.md, "Kappa per operating
# region") on the paper's valves, the selection seeds 0-4, with paper_study_all.yaml's settings
# (2500 episodes, an evaluation every 5, the 5 s and 2.5 s schedules and the noise evaluations at
# seed 2000), so that its runs stand beside paper_study_all's pirl_valve* groups (the one kappa)
# on the same seeds.
# The region keys are the shipped ones (pirl_valve*.yaml), named here so that the sweep stays this
# measurement if the shipped configuration moves. The held-out measurement: heldout_safe_paper.yaml
# (seeds 10-19, the shipped configuration), which nothing is chosen on.
#   valverl sweep experiments/sweeps/sel_region_paper.yaml --out runs/sel_region_paper --jobs 2
#   valverl stats runs/sel_region_paper --no-oracle
name: sel_region_paper
experiments: [../pirl_valve1.yaml, ../pirl_valve2.yaml, ../pirl_valve3.yaml]
seeds: [0, 1, 2, 3, 4]
set: [episodes=2500, eval.every=5, agent.assurance.region_step=0.1, agent.assurance.region_reference=0.7]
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
  types: [pi]
  valves: [valve1, valve2, valve3]
