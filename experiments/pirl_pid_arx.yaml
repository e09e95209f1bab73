# PI-RL (section IV) over a PID guide on the ARX model of valve 1 (envs/arx_env.h): the guide
# is the paper's PI (k_p = -r1, k_i T = r0 + r1 from the published gains) plus a derivative on
# the output through a first-order filter (agents/guides/pid_guide.h). The filter's state is the
# guide's memory: the entry pid.previous_derivative appended to the observation, reset each
# episode (core/observation_memory.h), so the actor, the critics and the replay see it and the
# guide at a stored next observation is exactly what it computed there.
#   valverl train experiments/pirl_pid_arx.yaml --seeds 0-4 --jobs 2 --out runs/pid_arx
name: pirl_pid_arx
seed: 0
episodes: 300
checkpoint_every: 100
env:
  type: arx
  preset: valve1        # the paper's valve-1 model, U, sensor noise (0.003) and PI gains
  schedule: random      # one random reference per episode (section II-C)
  episode_steps: 100    # 5 s at 50 ms
  initial: random
agent:
  type: pirl
  eta: 0.5              # S(U) of width eta |U|, as pirl_paper_valve1.yaml
  hidden: [64, 64]
  gamma: 0.99
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  tau: 0.005
  batch_size: 256
  buffer_size: 30000    # the whole 300 x 100-step budget
  learning_starts: 1000
  updates_per_step: 1
  policy_delay: 2
  exploration_noise: 0.1   # std in half-widths of S(U)
  target_noise: 0.2
  target_noise_clip: 0.5
  zero_init_output: true   # starts exactly as the PID
guide:
  type: pid
  gains: preset         # k_p and k_i from the env's published PI
  kd: 0.05              # derivative gain [s]
  derivative_filter_s: 0.1   # T_f: two control periods
eval:
  every: 25
  episodes: 10
  seed: 1000            # the same references for every agent and seed
  schedule: random
