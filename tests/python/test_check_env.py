"""Every registered env, in the spirit of gymnasium's check_env: spaces, dtypes, reset
determinism by seed, step types, the time limit."""

import unittest

import numpy as np

import valverl

# The bench env needs a valve on a serial port: here it must refuse cleanly, not crash.
NEEDS_A_BENCH = {"hardware"}


def every_env():
    """(label, make's arguments) for every registered env type, every embedded valve."""
    out = []
    for t in valverl.env_types():
        if t in NEEDS_A_BENCH:
            continue
        if t == "valve":
            out += [(v, {"name_or_file": v}) for v in valverl.valves()]
        else:
            out.append((t, {"name_or_file": t}))
    return out


def rollout(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    trace = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        trace += [obs, np.array([reward, info["reference"], info["error"]])]
        if terminated or truncated:
            obs, _ = env.reset()
            trace.append(obs)
    return trace


class CheckEveryEnv(unittest.TestCase):
    def test_registry_is_covered(self):
        types = set(valverl.env_types())
        self.assertTrue({"valve", "arx"} <= types, types)
        self.assertGreaterEqual(len(valverl.valves()), 3)

    def test_every_env(self):
        for label, kwargs in every_env():
            with self.subTest(env=label):
                self.check(valverl.make(**kwargs), label)
                self.check(valverl.make(dtype=np.float64, **kwargs), label)

    def check(self, env, label):
        obs_space, act_space = env.observation_space, env.action_space
        for space in (obs_space, act_space):
            for attr in ("low", "high", "shape", "dtype", "sample", "contains"):
                self.assertTrue(hasattr(space, attr), (label, attr))
        n = len(env.task.observation_names)
        self.assertEqual(obs_space.shape, (n,))
        self.assertEqual(act_space.shape, (1,))
        self.assertEqual(act_space.dtype, np.float32)
        self.assertEqual(float(act_space.low[0]), np.float32(env.task.control_min))
        self.assertEqual(float(act_space.high[0]), np.float32(env.task.control_max))
        self.assertIn("render_fps", env.metadata)

        obs, info = env.reset(seed=123)
        self.assertIsInstance(info, dict)
        self.assertIsInstance(obs, np.ndarray)
        self.assertEqual(obs.dtype, obs_space.dtype)
        self.assertTrue(obs_space.contains(obs), (label, obs))
        a = act_space.sample()
        self.assertTrue(act_space.contains(a))
        obs, reward, terminated, truncated, info = env.step(a)
        self.assertTrue(obs_space.contains(obs))
        self.assertIsInstance(reward, float)
        self.assertIsInstance(terminated, bool)
        self.assertIsInstance(truncated, bool)
        self.assertLessEqual(reward, 0.0)  # minus a cost
        for key in ("reference", "angle", "error", "clamped"):
            self.assertIn(key, info)

        # Same seed, same episode; another seed, another one.
        steps = env.task.max_episode_steps + 5
        a, b = rollout(env, 9, steps), rollout(env, 9, steps)
        c = rollout(env, 10, steps)
        self.assertEqual(len(a), len(b))
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
        self.assertFalse(all(np.array_equal(x, y) for x, y in zip(a, c)))

        # The time limit ends the episode truncated, never terminated.
        env.reset(seed=0)
        for k in range(env.task.max_episode_steps):
            _, _, terminated, truncated, _ = env.step(act_space.sample())
            self.assertFalse(terminated)
            self.assertEqual(truncated, k == env.task.max_episode_steps - 1)
        env.close()

    def test_every_guide_on_every_env(self):
        for label, kwargs in every_env():
            env = valverl.make(dtype=np.float64, **kwargs)
            obs, _ = env.reset(seed=1)
            for g in valverl.guide_types():
                with self.subTest(env=label, guide=g):
                    try:
                        policy = valverl.guide(g, env)
                    except valverl.ConfigError as e:
                        # A guide with memory (core/observation_memory.h) reads entries the
                        # trainer appends, "<guide>.<name>", which a bare env lacks: refused
                        # with the entry named.
                        self.assertIn("needs the observation entry '" + g + ".", str(e))
                        continue
                    u = policy(obs)
                    self.assertEqual(u.shape, (1,))
                    self.assertTrue(env.task.control_min <= u[0] <= env.task.control_max)
                    env.step(u)

    def test_bench_env_refuses_cleanly(self):
        for t in sorted(NEEDS_A_BENCH & set(valverl.env_types())):
            with self.subTest(env=t), self.assertRaises(Exception) as e:
                valverl.make(t, port="/dev/null/no-valve-here")
            self.assertIsInstance(e.exception, (ValueError, RuntimeError, OSError))


class FallbackBox(unittest.TestCase):
    def test_box_interface(self):
        box = valverl.FallbackBox(low=np.float32(0.0), high=np.float32(0.8), shape=(1,))
        box.seed(3)
        samples = np.array([box.sample() for _ in range(500)])
        self.assertEqual(samples.dtype, np.float32)
        self.assertTrue(all(box.contains(s) for s in samples))
        self.assertGreater(samples.min(), -1e-9)
        self.assertLess(samples.max(), 0.8 + 1e-7)
        self.assertGreater(samples.std(), 0.15)  # uniform over [0, 0.8]: 0.23
        self.assertFalse(box.contains(np.array([0.9], np.float32)))
        self.assertFalse(box.contains(np.array([0.1, 0.2], np.float32)))
        box.seed(3)
        np.testing.assert_array_equal(box.sample(), samples[0])
        inf = valverl.FallbackBox(-np.inf, np.inf, shape=(4,))
        self.assertTrue(inf.contains(inf.sample()))


if __name__ == "__main__":
    unittest.main()
