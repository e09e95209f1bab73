# PI-RL with the Q-filter and the reopening trust region on valve 2: the shipped configuration
# before runtime assurance (docs/safety.md), chosen on valves 1-3 x seeds 0-4, kept to reproduce
# its published tables. It reads the guide's evaluation MSE, which needs a copy of the plant, and
# its Q-filter needs the critics, so it cannot go on the board. The shipped one: pirl_valve2.yaml.
#   valverl train experiments/pirl_qfilter_valve2.yaml --seeds 0-4 --jobs 2 --out runs/pirl_qfilter
base: pirl_paper_valve2.yaml  # the paper's PI-RL; the keys below are what this one changes
name: pirl_qfilter_valve2
agent:
  critic_warmup: 2000      # 20 episodes of critic-only steps, acting as the PI plus noise
  q_filter: true           # act as the PI wherever the critics expect no gain from the perturbation
  trust_region:            # S(U) opens x2 after an evaluation below the PI, closes x1/4 after one above
    growth: 2
    shrink: 0.25
    initial: 0.05
    floor: 0.05            # never shut: every evaluation keeps testing the actor
