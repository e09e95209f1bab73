# PI-RL, the shipped configuration, on valve 1: the paper's PI-RL plus issue 12's safety mechanisms,
# within 1.2x its PI at every evaluation (every 5 episodes) of 15 runs of 2500 episodes
# (valves 1-3 x seeds 0-4), within issue 12's episode-100 targets, and tracking as well as the
# paper's PI-RL at the end (README, "A safe PI-RL"). The paper's own: pirl_paper_valve1.yaml.
#   valverl train experiments/pirl_valve1.yaml --seeds 0-4 --jobs 2 --out runs/pirl
base: pirl_paper_valve1.yaml  # the paper's PI-RL; the keys below are what this one changes
name: pirl_valve1
agent:
  critic_warmup: 2000      # 20 episodes of critic-only steps, acting as the PI plus noise
  q_filter: true           # act as the PI wherever the critics expect no gain from the perturbation
  trust_region:            # S(U) opens x2 after an evaluation below the PI, closes x1/4 after one above
    growth: 2
    shrink: 0.25
    initial: 0.05
    floor: 0.05            # never shut: every evaluation keeps testing the actor
