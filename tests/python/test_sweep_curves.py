"""examples/python/sweep_curves.py on a real (tiny) sweep: every run's evaluations read into
pandas, a figure, and the PI's MSE on the runs' evaluation references equal to
`valverl eval --controller pi`'s on them."""

import json
import os
import shutil
import subprocess
import sys
import unittest

from common import BIN, SOURCE_DIR, eval_json, tmpdir

EXAMPLE = os.path.join(SOURCE_DIR, "examples", "python", "sweep_curves.py")


class SweepCurves(unittest.TestCase):
    def test_sweep_to_pandas_and_figure(self):
        out = tmpdir()
        try:
            exps = [os.path.join(SOURCE_DIR, "experiments", f) for f in
                    ("td3_valve1.yaml", "pirl_paper_valve3.yaml")]
            sweep = os.path.join(out, "sweep.yaml")
            with open(sweep, "w") as f:
                f.write(f"name: py\nexperiments: [{exps[0]}, {exps[1]}]\nseeds: [0, 1]\n"
                        "set: [episodes=6, eval.every=3, eval.episodes=3, agent.learning_starts=200]\n")
            p = subprocess.run([BIN, "sweep", sweep, "--out", os.path.join(out, "s"), "--jobs", "2"],
                               capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stderr)
            result = os.path.join(out, "r.json")
            q = subprocess.run([sys.executable, EXAMPLE, os.path.join(out, "s"), "--out",
                                os.path.join(out, "c.png"), "--csv", os.path.join(out, "e.csv"),
                                "--json", result], capture_output=True, text=True)
            self.assertEqual(q.returncode, 0, q.stderr)
            self.assertGreater(os.path.getsize(os.path.join(out, "c.png")), 10000)
            with open(result) as f:
                r = json.load(f)
            self.assertEqual(r["evaluations"], 2 * 2 * 3)  # 2 experiments x 2 seeds x 3 rows
            for name, valve in (("td3_valve1", "valve1"), ("pirl_paper_valve3", "valve3")):
                want = eval_json("--valve", valve, "--controller", "pi", "--episodes", 3,
                                 "--seed", 1000)
                self.assertEqual(repr(r["pi_mse"][name]), repr(want["mse"]), name)
        finally:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    unittest.main()
