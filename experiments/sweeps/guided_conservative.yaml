# A second ablation: can a more conservative actor keep PI-RL at its PI's
# level while it learns? The first ablation (guided_ablation.yaml, blas kernels) tried the
# mechanisms alone and combined; this one, on the native kernels, tries slowing the actor's
# first steps instead: a longer critic warm-up, a quarter of the actor's learning rate, a
# narrower S(U), and the first ablation's best variant with a longer warm-up. Same protocol:
# 3 valves x 5 seeds, 100 episodes, evaluated every 5 episodes from episode 0.
#   valverl sweep experiments/sweeps/guided_conservative.yaml --out runs/guided_conservative --jobs 2
#   valverl stats runs/guided_conservative --no-oracle --json
name: guided_conservative
experiments:
  - ../pirl_paper_valve1.yaml
  - ../pirl_paper_valve2.yaml
  - ../pirl_paper_valve3.yaml
variants:
  paper: []                                          # today's PI-RL
  warmup3k: [agent.critic_warmup=3000]               # 30 episodes critic-only, acting as PI + noise
  actor_lr_quarter: [agent.actor_lr=0.00025]         # the actor moves 4x slower
  warmup2k_lr_quarter: [agent.critic_warmup=2000, agent.actor_lr=0.00025]
  eta_quarter: [agent.eta=0.25]                      # S(U) half as wide
  reopen_qfilter_quarter_warmup2k: [agent.trust_region.growth=2, agent.trust_region.shrink=0.25,
                                    agent.trust_region.initial=0.05, agent.trust_region.floor=0.05,
                                    agent.q_filter=true, agent.critic_warmup=2000]
  # Second round, after warmup3k came nearest (14 of 15 runs within 1.2x):
  warmup4k: [agent.critic_warmup=4000]
  warmup5k: [agent.critic_warmup=5000]
  warmup3k_lr_half: [agent.critic_warmup=3000, agent.actor_lr=0.0005]
  warmup3k_qfilter: [agent.critic_warmup=3000, agent.q_filter=true]
seeds: [0, 1, 2, 3, 4]
set: [episodes=100, eval.every=5, checkpoint_every=0]
evaluations:                                         # final tracking (Fig. 4), as guided_ablation
  - {name: track5s, schedule: 5s, episodes: 10, seed: 2000}
  - {name: track2.5s, schedule: 2.5s, episodes: 10, seed: 2000}
