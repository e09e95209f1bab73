"""examples/python/td3.py (plain PyTorch through valverl.make) beats the PI on valve 1 within
its stated budget (80 episodes), on its evaluation references and on held-out ones."""

import json
import os
import shutil
import subprocess
import sys
import unittest

from common import SOURCE_DIR, tmpdir

EXAMPLE = os.path.join(SOURCE_DIR, "examples", "python", "td3.py")
SEEDS = (1, 2, 3)


class Td3Example(unittest.TestCase):
    def test_beats_the_pi_within_the_budget(self):
        out = tmpdir()
        self.addCleanup(shutil.rmtree, out, True)
        for seed in SEEDS:
            with self.subTest(seed=seed):
                path = os.path.join(out, f"seed{seed}.json")
                p = subprocess.run([sys.executable, EXAMPLE, "--seed", str(seed), "--json", path],
                                   capture_output=True, text=True, env=os.environ)
                self.assertEqual(p.returncode, 0, p.stderr)
                print(p.stdout.strip().splitlines()[-1], file=sys.stderr)
                with open(path) as f:
                    r = json.load(f)
                self.assertEqual(r["budget_episodes"], 80)
                self.assertIsNotNone(r["beat_pi_at_episode"], p.stdout)
                self.assertLess(r["eval_mse"], r["pi_eval_mse"])
                self.assertLess(r["test_mse"], r["pi_test_mse"], p.stdout)


if __name__ == "__main__":
    unittest.main()
