"""valverl.train, load_policy and read_run: a policy from Python acts as `eval --policy`."""

import os
import shutil
import unittest

import numpy as np

from common import SOURCE_DIR, eval_json, run_episodes, tmpdir

import valverl

CONFIG = os.path.join(SOURCE_DIR, "experiments", "td3_valve1.yaml")
EPISODES = 12
EVAL_EVERY = 4


class TrainedPolicy(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tmpdir()
        cls.run_dir = valverl.train(
            CONFIG,
            out=os.path.join(cls.dir, "run"),
            seed=3,
            episodes=EPISODES,
            agent={"learning_starts": 300, "hidden": [16, 16], "batch_size": 64},
            eval={"every": EVAL_EVERY, "episodes": 2},
        )

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def test_policy_gives_eval_policys_mse_exactly(self):
        policy = valverl.load_policy(self.run_dir)
        self.assertIn("td3", policy.describe().lower())
        for dtype in (np.float64, np.float32):
            with self.subTest(dtype=dtype):
                want = eval_json("--policy", self.run_dir, "--schedule", "5s", "--episodes", 3,
                                 "--seed", 4)
                env = valverl.make("valve1", schedule="5s", dtype=dtype)
                got, _ = run_episodes(env, policy, 3, 4)
                self.assertEqual(got["steps"], want["steps"])
                self.assertEqual(repr(got["mse"]), repr(want["mse"]))

    def test_policy_acts_on_batches(self):
        policy = valverl.load_policy(self.run_dir)
        env = valverl.make("valve1", dtype=np.float64)
        rows = np.stack([env.reset(seed=s)[0] for s in range(5)])
        batch = policy(rows)
        self.assertEqual(batch.shape, (5, 1))
        for k in range(5):
            self.assertEqual(batch[k, 0], policy(rows[k])[0])

    def test_read_run_tables_config_and_metadata(self):
        run = valverl.read_run(self.run_dir)
        self.assertEqual(len(run.train["episode"]), EPISODES)
        self.assertIn("mse", run.eval)
        self.assertEqual(run.config["seed"], 3)
        self.assertEqual(run.config["agent"]["hidden"], [16, 16])
        self.assertIn("valverl train", run.attrs["command"])
        self.assertEqual(str(run.attrs["seed"]), "3")
        # The last evaluation is the final policy's, on the run's eval references.
        want = eval_json("--policy", self.run_dir, "--episodes", 2, "--seed", 1000)
        self.assertEqual(repr(float(run.eval["mse"][-1])), repr(want["mse"]))
        frame = run.frames["train"]
        self.assertEqual(list(frame.columns), list(run.train))
        self.assertEqual(len(frame), EPISODES)

    def test_train_refuses_bad_input_with_the_clis_message(self):
        with self.assertRaises(KeyError) as e:
            valverl.train(CONFIG, out=os.path.join(self.dir, "bad"), episodes=1,
                          agent={"hiden": [4]})
        self.assertIn("unknown key", str(e.exception))
        self.assertIn("hiden", str(e.exception))
        with self.assertRaises(ValueError):
            valverl.train(CONFIG, out=os.path.join(self.dir, "bad"), seeds="0-3")


if __name__ == "__main__":
    unittest.main()
