# PI-RL, the shipped configuration, on valve 3: the paper's PI-RL with runtime assurance
# (docs/safety.md, "Runtime assurance"). The run identifies an ARX from its first 10 episodes
# and calibrates it on the next 20, acting as the PI; then a decision module beside the learner
# gives a tick to the PI whenever the learner's control, with the recovery the model predicts
# for it, would take the episode's cost past (1 + alpha) the PI's predicted cost plus a slack,
# in training and in evaluation. alpha = 0.1 comes from the 1.2x target, not from tuning.
# The paper's own: pirl_paper_valve3.yaml.
#   valverl train experiments/pirl_valve3.yaml --seeds 0-4 --jobs 2 --out runs/pirl
base: pirl_paper_valve3.yaml  # the paper's PI-RL; the keys below are what this one changes
name: pirl_valve3
label: pirl_assured   # its rows in a sweep's tables, beside the paper's PI-RL (label pirl)
agent:
  critic_warmup: 2000      # 20 episodes of critic-only steps before the actor's first
  assurance:
    enabled: true
    alpha: 0.1             # the budget: (1 + alpha) x the PI's predicted cost
    slack: 0.05            # plus 5 % of a PI episode's cost
    identify_episodes: 10  # acting as the PI: the ARX's data
    calibration_episodes: 20  # guide alone: kappa, the model's lower calibration quantile
    excess_factor: 2       # the ARX's predicted recovery excess, doubled: it has no dry friction
    guard: 6               # the guide alone if the episodes are not one plant's (docs/safety.md)
    evaluation_budget: true  # an evaluation's episodes share its budget: its MSE is what is bounded
    region_step: 0.1       # kappa per operating region: small steps (dry friction holds them) apart
    region_reference: 0.7  # and upper references (the ARX's reach ends) apart (docs/safety.md)
