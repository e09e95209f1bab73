# The safety ablation: PI-RL as the paper runs it, each safety mechanism alone, and combined,
# on the 3 valves x 5 seeds, 100 episodes, evaluated every 5 episodes from episode 0 (what the
# safety ratio needs: worst eval MSE / the guide's on the same references).
#   valverl sweep experiments/sweeps/guided_ablation.yaml --out runs/guided_ablation --jobs 1
#   valverl stats runs/guided_ablation --no-oracle     # safety, cumulative cost per variant
#   valverl curves runs/guided_ablation/runs           # the same per agent:variant x valve
# Keys: agents/guided.h (`valverl config --describe agent.pirl`).
name: guided_ablation
experiments:
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
variants:
  paper: []                                    # today's PI-RL
  warmup: [agent.critic_warmup=1000]           # 10 episodes critic-only, acting as PI + noise
  combined: [agent.critic_warmup=1000, agent.trust_region.step=0.25,
             agent.q_filter=true]
  qfilter: [agent.q_filter=true]
  trust: [agent.trust_region.step=0.25]        # opens from 1/4 of S(U) on evaluations below the PI
  mixing: [agent.target_mixing=1]              # PAG's lambda = 1: the guide's next action
  beta: [agent.beta.initial=1, agent.beta.decay=0.5, agent.beta.every_steps=1000]
  # The trust region that reopens (agents/guided.h, TrustRegion): x2 after an evaluation below
  # the PI, x1/2 after one above, never below 5 % of S(U), so each evaluation stays evidence.
  reopen: [agent.trust_region.growth=2, agent.trust_region.initial=0.05,
           agent.trust_region.floor=0.05]
  reopen_warmup: [agent.trust_region.growth=2, agent.trust_region.initial=0.05,
                  agent.trust_region.floor=0.05, agent.critic_warmup=1000]
  reopen_qfilter: [agent.trust_region.growth=2, agent.trust_region.initial=0.05,
                   agent.trust_region.floor=0.05, agent.q_filter=true]
  reopen_all: [agent.trust_region.growth=2, agent.trust_region.initial=0.05,
               agent.trust_region.floor=0.05, agent.critic_warmup=1000, agent.q_filter=true]
  # Nocedal & Wright's x1/4 after a bad evaluation, with the Q-filter: the nearest to the safety
  # target (README, Ablation), not shipped: one run of 15 above 1.2x, tracking worse
  reopen_qfilter_quarter: [agent.trust_region.growth=2, agent.trust_region.shrink=0.25,
                           agent.trust_region.initial=0.05, agent.trust_region.floor=0.05,
                           agent.q_filter=true]
seeds: [0, 1, 2, 3, 4]
set: [episodes=100, eval.every=5, checkpoint_every=0]
evaluations:                                   # final tracking (Fig. 4), as learners_300
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
