"""valverl.make on valve 1 runs `valverl eval`'s episodes: same seed, same MSE to the bit."""

import math
import unittest

import numpy as np

from common import eval_json, run_episodes

import valverl


def python_pi(env):
    """The paper's PI in velocity form (agents/guides/pi_guide.h), written here in Python:
    u_t = u_{t-1} - r0 alpha_t - r1 alpha_{t-1} + (r0 + r1) alpha_ref_t, clamped to U."""
    r0 = env.task.metadata["pi.r0"]
    r1 = env.task.metadata["pi.r1"]
    lo, hi = env.task.control_min, env.task.control_max
    names = env.task.observation_names
    ref, prev, ang, up = (names.index(n) for n in
                          ("reference", "previous_angle", "angle", "previous_control"))

    def act(x):
        u = float(x[up]) - r0 * float(x[ang]) - r1 * float(x[prev]) + (r0 + r1) * float(x[ref])
        return np.array([min(max(u, lo), hi)])

    return act


class PiLoopMatchesEval(unittest.TestCase):
    # (eval's options, make's keys, episodes, seed)
    CASES = [
        (["--schedule", "5s"], {"schedule": "5s"}, 3, 7),
        ([], {}, 5, 3),
        (["--schedule", "2.5s", "--steps", "200", "--output-noise", "0.01", "--control-noise",
          "0.02"], {"schedule": "2.5s", "episode_steps": 200,
                    "noise": {"output_std": 0.01, "control_std": 0.02}}, 2, 11),
    ]

    def check(self, make_policy, dtype):
        for args, keys, episodes, seed in self.CASES:
            with self.subTest(args=args, dtype=dtype):
                want = eval_json("--valve", "valve1", "--controller", "pi", "--episodes",
                                 episodes, "--seed", seed, *args)
                env = valverl.make("valve1", dtype=dtype, **keys)
                got, _ = run_episodes(env, make_policy(env), episodes, seed)
                self.assertEqual(got["steps"], want["steps"])
                self.assertEqual(got["episodes"], want["episodes"])
                # To the last digit: the same doubles, not close ones.
                self.assertEqual(repr(got["mse"]), repr(want["mse"]))
                self.assertEqual(repr(got["l2"]), repr(want["l2"]))
                self.assertEqual(repr(got["mean_cost"]), repr(want["mean_cost"]))

    def test_python_pi_on_float64_observations_gives_evals_mse_exactly(self):
        self.check(python_pi, np.float64)

    def test_bound_pi_guide_gives_evals_mse_exactly(self):
        self.check(lambda env: valverl.guide("pi", env), np.float64)

    def test_float32_observations_round_the_pi_inputs_only(self):
        # A PI on float32 observations is another controller (its inputs rounded to 24 bits,
        # the valve's hysteresis carries the difference on): its MSE is near eval's, not
        # eval's. dtype=np.float64 is what gives the bits.
        args, keys, episodes, seed = self.CASES[0]
        want = eval_json("--valve", "valve1", "--controller", "pi", "--episodes", episodes,
                         "--seed", seed, *args)
        env = valverl.make("valve1", **keys)
        got, _ = run_episodes(env, python_pi(env), episodes, seed)
        self.assertLess(abs(got["mse"] / want["mse"] - 1), 0.03)
        self.assertNotEqual(got["mse"], want["mse"])

    def test_metric_in_python_is_evals_sum(self):
        # EvalTally (bound) against the same sums done in Python: mse = sum sq / steps.
        env = valverl.make("valve1", dtype=np.float64, schedule="5s")
        got, sums = run_episodes(env, valverl.guide("pi", env), 2, 5)
        sq = sum(s[0] for s in sums)
        steps = sum(s[2] for s in sums)
        self.assertEqual(got["mse"], sq / steps)
        self.assertEqual(got["l2"], sum(math.sqrt(s[0]) for s in sums) / len(sums))


class Episodes(unittest.TestCase):
    def test_reset_seed_restarts_and_reset_continues(self):
        env = valverl.make("valve1")
        first = [env.reset(seed=4)[0], env.reset()[0], env.reset()[0]]
        again = [env.reset(seed=4)[0], env.reset()[0], env.reset()[0]]
        for a, b in zip(first, again):
            np.testing.assert_array_equal(a, b)
        self.assertFalse(np.array_equal(first[0], first[1]))
        other = valverl.make("valve1").reset(seed=5)[0]
        self.assertFalse(np.array_equal(first[0], other))

    def test_step_types_reward_and_info(self):
        env = valverl.make("valve1", schedule="5s")
        self.assertEqual(env.task.max_episode_steps, 400)  # as `eval --schedule 5s`
        obs, info = env.reset(seed=0)
        self.assertEqual(obs.dtype, np.float32)
        self.assertEqual(obs.shape, (4,))
        self.assertIsInstance(info, dict)
        obs, reward, terminated, truncated, info = env.step(np.array([0.3], np.float32))
        self.assertEqual(obs.dtype, np.float32)
        self.assertIsInstance(reward, float)
        self.assertIsInstance(terminated, bool)
        self.assertIsInstance(truncated, bool)
        for key in ("reference", "angle", "error", "clamped", "control", "step"):
            self.assertIn(key, info)
        # reward = -cost = -|alpha - alpha_ref| = -|error| (no output noise here).
        self.assertEqual(reward, -abs(info["error"]))
        self.assertEqual(info["step"], 1)
        self.assertEqual(info["control"], float(np.float32(0.3)))
        self.assertFalse(info["clamped"])
        for action in (np.float32(0.25), np.float64(0.25), 0.25, [0.25], np.array(0.25), 1):
            _, _, _, _, info = env.step(action)  # scalars, lists and 0-d arrays too
            self.assertEqual(info["control"], 0.25 if action != 1 else 0.8)
        _, _, _, _, info = env.step(np.array([0.95], np.float32))
        self.assertTrue(info["clamped"])
        self.assertEqual(info["control"], 0.8)

    def test_the_action_channels_are_the_specs(self):
        for name, channel in (("valve1", "pwm"), ("arx", "control")):
            env = valverl.make(name)
            lo, hi = env.task.control_min, env.task.control_max
            self.assertEqual(env.task.actions, [{"name": channel, "min": lo, "max": hi}])
            self.assertEqual(env.action_space.shape, (1,))
            self.assertEqual(float(env.action_space.low[0]), float(np.float32(lo)))
            self.assertEqual(float(env.action_space.high[0]), float(np.float32(hi)))
        venv = valverl.make_vec("valve1", num_envs=3)
        self.assertEqual(venv.action_space.shape, (3, 1))
        self.assertEqual(venv.single_action_space.shape, (1,))

    def test_episode_ends_truncated_at_its_length(self):
        env = valverl.make("valve1", episode_steps=7)
        env.reset(seed=1)
        flags = [env.step(0.4)[3] for _ in range(7)]
        self.assertEqual(flags, [False] * 6 + [True])

    def test_make_by_file_and_type(self):
        import os
        from common import SOURCE_DIR

        exp = os.path.join(SOURCE_DIR, "experiments", "td3_valve1.yaml")
        a = valverl.make(exp)
        b = valverl.make("valve1")
        np.testing.assert_array_equal(a.reset(seed=2)[0], b.reset(seed=2)[0])
        valve_file = os.path.join(SOURCE_DIR, "envs", "valves", "valve2.yaml")
        c = valverl.make(valve_file)
        self.assertEqual(c.task.metadata, valverl.make("valve2").task.metadata)
        # Ids of Gymnasium's form (its registration.ENV_ID_RE), a file's from its base name.
        env_id_re = r"^(?:(?P<namespace>[\w:-]+)\/)?(?:(?P<name>[\w:.-]+?))(?:-v(?P<version>\d+))?$"
        self.assertEqual(c.spec.id, "valverl/Valve2-v0")
        self.assertRegex(a.spec.id, env_id_re)
        arx = valverl.make("arx", preset="valve1", episode_steps=50)
        self.assertEqual(arx.task.max_episode_steps, 50)
        self.assertIn("pi.r0", arx.task.metadata)
        self.assertIn("episode_steps: 50", arx.config())


if __name__ == "__main__":
    unittest.main()
