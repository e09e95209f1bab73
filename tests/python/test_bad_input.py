"""Bad input raises a Python exception carrying the CLI's message, never a crash."""

import math
import unittest

import numpy as np

from common import cli

import valverl


def cli_error(*args):
    code, _, err = cli(*args, check=False)
    assert code != 0, args
    return err


class BadInput(unittest.TestCase):
    def setUp(self):
        self.env = valverl.make("valve1")
        self.env.reset(seed=0)

    def test_wrong_action_shape(self):
        for action in (np.zeros(2), np.zeros((1, 2)), [0.1, 0.2], np.zeros(0)):
            with self.subTest(action=action), self.assertRaises(ValueError) as e:
                self.env.step(action)
            self.assertIn("expected shape (1,)", str(e.exception))
        with self.assertRaises(ValueError):
            self.env.step("0.3")
        with self.assertRaises(ValueError):
            self.env.step(10**400)  # no float holds it

    def test_non_finite_action(self):
        for u in (math.nan, math.inf, -math.inf):
            for action in (u, np.array([u]), np.array([u], np.float32)):
                with self.subTest(action=action), self.assertRaises(ValueError) as e:
                    self.env.step(action)
                self.assertIn("is not a finite control (range [0, 0.8])", str(e.exception))
        # The env is still usable: the refused action did not step it.
        _, _, _, _, info = self.env.step(0.3)
        self.assertEqual(info["step"], 1)

    def test_unknown_env_name(self):
        with self.assertRaises(KeyError) as e:
            valverl.make("valve9")
        msg = str(e.exception)
        self.assertIn("unknown env 'valve9'", msg)
        for name in ("arx", "valve", "valve1", "valve3"):
            self.assertIn(name, msg)
        self.assertIsInstance(e.exception, valverl.UnknownNameError)

    def test_unknown_key_carries_the_clis_message(self):
        with self.assertRaises(KeyError) as e:
            valverl.make("valve1", schedul="5s")
        py = str(e.exception)
        # The CLI's message for the same key: the same text after the source's name.
        err = cli_error("eval", "--set", "schedul=5s", "--episodes", "1")
        tail = "key 'schedul': unknown key (known keys here:"
        self.assertIn(tail, py)
        self.assertIn(tail, err)
        self.assertEqual(py[py.index(tail):], err[err.index(tail):].strip())

    def test_out_of_range_value_carries_the_clis_message(self):
        with self.assertRaises(ValueError) as e:
            valverl.make("valve1", episode_steps=0)
        py = str(e.exception)
        self.assertNotIsInstance(e.exception, KeyError)
        err = cli_error("eval", "--steps", "0", "--episodes", "1")
        tail = "key 'episode_steps':"
        self.assertIn(tail, py)
        self.assertEqual(py[py.index(tail):], err[err.index(tail):].strip())
        with self.assertRaises(ValueError) as e:
            valverl.make("valve1", schedule="wobble")
        self.assertIn("wobble", str(e.exception))

    def test_unknown_guide(self):
        with self.assertRaises(KeyError) as e:
            valverl.guide("lqr", self.env)
        self.assertIn("unknown guide 'lqr' (registered:", str(e.exception))
        self.assertIn("pi", str(e.exception))

    def test_step_after_the_episode_ended(self):
        env = valverl.make("valve1", episode_steps=3)
        env.reset(seed=0)
        for _ in range(3):
            env.step(0.2)
        with self.assertRaises(RuntimeError) as e:
            env.step(0.2)
        self.assertIn("after the episode ended (truncated at step 3): call reset()",
                      str(e.exception))
        env.reset()
        env.step(0.2)  # a reset starts the next one

    def test_step_before_reset(self):
        with self.assertRaises(RuntimeError) as e:
            valverl.make("valve1").step(0.2)
        self.assertIn("before reset()", str(e.exception))

    def test_bad_seed_dtype_and_options(self):
        for seed in (-1, 2**64, 1.5, "3"):
            with self.subTest(seed=seed), self.assertRaises(ValueError):
                self.env.reset(seed=seed)
        with self.assertRaises(ValueError):
            valverl.make("valve1", dtype=np.int32)
        with self.assertRaises(ValueError):
            self.env.reset(options={"initial": "rest"})

    def test_missing_file_and_policy(self):
        with self.assertRaises(KeyError):
            valverl.make("/nonexistent/env.yaml")
        with self.assertRaises(ValueError) as e:
            valverl.load_policy("/nonexistent/run")
        self.assertIn("not a run directory (no config.yaml)", str(e.exception))

    def test_observation_of_wrong_size_for_a_guide(self):
        pi = valverl.guide("pi", self.env)
        with self.assertRaises(ValueError) as e:
            pi(np.zeros(3))
        self.assertIn("expected shape (4,) or (n, 4)", str(e.exception))


if __name__ == "__main__":
    unittest.main()
