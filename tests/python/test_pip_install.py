"""`pip install .` (pyproject.toml, its in-tree backend, python/setup.py) installs a working
valverl. Offline here: --no-build-isolation --no-index with Debian's setuptools and pybind11,
and VALVERL_BUILD_DIR reusing the configured build tree (a fresh CMake build would rebuild
the whole library)."""

import os
import shutil
import subprocess
import sys
import unittest

from common import BIN, SOURCE_DIR, tmpdir


class PipInstall(unittest.TestCase):
    def test_install_and_import(self):
        build = os.path.dirname(os.path.dirname(BIN))  # BUILD/experiments/valverl
        target = tmpdir()
        try:
            p = subprocess.run(
                [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-index",
                 "--no-deps", "--target", target, SOURCE_DIR],
                capture_output=True, text=True, env={**os.environ, "VALVERL_BUILD_DIR": build})
            self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
            code = ("import valverl, sys; assert valverl.__file__.startswith(sys.argv[1]), "
                    "valverl.__file__; e = valverl.make('valve1'); e.reset(seed=0); "
                    "print(e.step(0.3)[1])")
            env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
            env["PYTHONPATH"] = target
            q = subprocess.run([sys.executable, "-c", code, target], capture_output=True,
                               text=True, env=env, cwd=target)
            self.assertEqual(q.returncode, 0, q.stderr)
            self.assertLess(float(q.stdout), 0.0)
        finally:
            shutil.rmtree(target, ignore_errors=True)


if __name__ == "__main__":
    unittest.main()
