"""TD3 (Fujimoto et al. 2018) in plain PyTorch, CleanRL style, on valverl's valve 1.

Trains through valverl.make("valve1") (the paper's task, section II-C: one random reference
per 5 s episode) and compares with the paper's PI on the same evaluation references:
every --eval-every episodes the deterministic policy runs --eval-episodes episodes from
--eval-seed, the PI the same ones. The budget: --episodes (default 80, 8,000 env steps);
training stops at the first evaluation that beats the PI. Selection is not evaluation: the
policy that beat it is then scored against the PI on held-out references (--test-seed).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/td3.py --seed 1
"""

import argparse
import copy
import json
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import valverl


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, default=1, help="seed of networks, noise and training references")
    p.add_argument("--episodes", type=int, default=80, help="training budget in episodes (100 steps each)")
    p.add_argument("--learning-starts", type=int, default=1000, help="env steps of uniform actions first")
    p.add_argument("--batch-size", type=int, default=256, help="minibatch size")
    p.add_argument("--hidden", type=int, default=64, help="units in each of the 2 hidden layers")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam's step for actor and critics")
    p.add_argument("--gamma", type=float, default=0.99, help="discount")
    p.add_argument("--tau", type=float, default=0.005, help="Polyak rate of the target networks")
    p.add_argument("--exploration-noise", type=float, default=0.1, help="std, in half-widths of U")
    p.add_argument("--policy-noise", type=float, default=0.2, help="target smoothing noise std")
    p.add_argument("--noise-clip", type=float, default=0.5, help="target smoothing noise clip")
    p.add_argument("--policy-delay", type=int, default=2, help="critic updates per actor update")
    p.add_argument("--eval-every", type=int, default=10, help="episodes between evaluations")
    p.add_argument("--eval-episodes", type=int, default=10, help="episodes per evaluation")
    p.add_argument("--eval-seed", type=int, default=1000, help="references of the evaluations")
    p.add_argument("--test-seed", type=int, default=2000, help="held-out references of the final test")
    p.add_argument("--json", help="write the result to this file")
    return p.parse_args()


class Actor(nn.Module):
    def __init__(self, n_obs, hidden):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_obs, hidden), nn.ReLU(), nn.Linear(hidden, hidden),
                                 nn.ReLU(), nn.Linear(hidden, 1), nn.Tanh())

    def forward(self, x):
        return self.net(x)  # in [-1, 1]: mapped onto U by to_control()


class Critic(nn.Module):
    def __init__(self, n_obs, hidden):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_obs + 1, hidden), nn.ReLU(),
                                 nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def forward(self, x, a):
        return self.net(torch.cat([x, a], 1))


def evaluate(env, act, episodes, seed):
    """valverl eval's metric: MSE over all steps of (alpha - alpha_ref)^2 (valverl.EvalTally)."""
    tally = valverl.EvalTally()
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        sq, cost, steps, done = 0.0, 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            sq, cost, steps = sq + info["error"] ** 2, cost - reward, steps + 1
            done = terminated or truncated
        tally.add_episode(sq, cost, steps)
    return tally.result()["mse"]


def main():
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    env, eval_env = valverl.make("valve1"), valverl.make("valve1")
    lo, hi = float(env.action_space.low[0]), float(env.action_space.high[0])
    to_control = lambda a: lo + (a + 1.0) * 0.5 * (hi - lo)  # noqa: E731
    n_obs = env.observation_space.shape[0]

    actor, qf1, qf2 = Actor(n_obs, args.hidden), Critic(n_obs, args.hidden), Critic(n_obs, args.hidden)
    actor_t, qf1_t, qf2_t = copy.deepcopy(actor), copy.deepcopy(qf1), copy.deepcopy(qf2)
    q_opt = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=args.lr)
    a_opt = torch.optim.Adam(actor.parameters(), lr=args.lr)
    size = args.episodes * env.task.max_episode_steps
    buf = {k: np.zeros((size, d), np.float32) for k, d in (("x", n_obs), ("a", 1), ("r", 1), ("x2", n_obs), ("d", 1))}

    def policy(obs):
        with torch.no_grad():
            return np.array([to_control(float(actor(torch.as_tensor(obs[None]))[0, 0]))])

    pi = valverl.guide("pi", eval_env)
    pi_mse = evaluate(eval_env, pi, args.eval_episodes, args.eval_seed)
    print(f"PI: eval mse {pi_mse:.6f} ({args.eval_episodes} episodes, seed {args.eval_seed})")
    t0, step, beat_at, mse = time.time(), 0, None, float("nan")
    for episode in range(1, args.episodes + 1):
        obs, _ = env.reset(seed=args.seed * 100003 + episode)  # every episode its own references
        done = False
        while not done:
            # ---- act: uniform first, then the actor plus Gaussian exploration noise
            if step < args.learning_starts:
                a = rng.uniform(-1.0, 1.0)
            else:
                with torch.no_grad():
                    a = float(actor(torch.as_tensor(obs[None]))[0, 0])
                a = float(np.clip(a + args.exploration_noise * rng.normal(), -1.0, 1.0))
            obs2, reward, terminated, truncated, _ = env.step(np.array([to_control(a)], np.float32))
            for k, v in (("x", obs), ("a", a), ("r", reward), ("x2", obs2), ("d", terminated)):
                buf[k][step] = v  # time limits are not terminals: bootstrap through them
            obs, done, step = obs2, terminated or truncated, step + 1
            if step < args.learning_starts:
                continue
            # ---- algorithm logic: clipped double-Q target with target policy smoothing
            idx = rng.integers(0, step, args.batch_size)
            x, act, r, x2, d = (torch.as_tensor(buf[k][idx]) for k in ("x", "a", "r", "x2", "d"))
            with torch.no_grad():
                noise = (torch.randn_like(act) * args.policy_noise).clamp(-args.noise_clip, args.noise_clip)
                a2 = (actor_t(x2) + noise).clamp(-1.0, 1.0)
                y = r + args.gamma * (1.0 - d) * torch.min(qf1_t(x2, a2), qf2_t(x2, a2))
            q_loss = F.mse_loss(qf1(x, act), y) + F.mse_loss(qf2(x, act), y)
            q_opt.zero_grad()
            q_loss.backward()
            q_opt.step()
            if step % args.policy_delay == 0:  # delayed actor and target updates
                a_loss = -qf1(x, actor(x)).mean()
                a_opt.zero_grad()
                a_loss.backward()
                a_opt.step()
                with torch.no_grad():
                    for net, tgt in ((actor, actor_t), (qf1, qf1_t), (qf2, qf2_t)):
                        for p, tp in zip(net.parameters(), tgt.parameters()):
                            tp.mul_(1.0 - args.tau).add_(args.tau * p)
        if episode % args.eval_every == 0:
            mse = evaluate(eval_env, policy, args.eval_episodes, args.eval_seed)
            print(f"episode {episode:4d}  steps {step:6d}  eval mse {mse:.6f}  "
                  f"({mse / pi_mse:.2f}x the PI)  {time.time() - t0:.0f} s", flush=True)
            if mse < pi_mse:
                beat_at = episode
                break

    # ---- held-out references: the selected policy against the PI on others
    test = evaluate(eval_env, policy, args.eval_episodes, args.test_seed)
    test_pi = evaluate(eval_env, pi, args.eval_episodes, args.test_seed)
    result = {"seed": args.seed, "budget_episodes": args.episodes, "beat_pi_at_episode": beat_at,
              "eval_mse": mse, "pi_eval_mse": pi_mse, "test_mse": test, "pi_test_mse": test_pi,
              "env_steps": step, "wall_s": time.time() - t0}
    print(f"{'beat the PI at episode ' + str(beat_at) if beat_at else 'did not beat the PI'}; "
          f"held-out (seed {args.test_seed}): TD3 {test:.6f}, PI {test_pi:.6f} ({test / test_pi:.2f}x)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
