"""The package: what it exports, and its Gymnasium registration.

Debian 12 has no gymnasium package, so here the registration runs against a stand-in module
that records gymnasium.register()'s arguments (and the entry points it names are then called
for real). Against a real gymnasium: tests/python/check_with_gymnasium.py, by hand.
"""

import os
import subprocess
import sys
import tempfile
import textwrap
import unittest

import valverl

STAND_IN = textwrap.dedent(
    """
    import types, sys
    registry = {}
    calls = []
    def register(id, **kw):
        calls.append((id, kw))
        registry[id] = kw
    class Env: pass
    class _Box:
        def __init__(self, low, high, shape=None, dtype=None):
            self.low, self.high, self.shape, self.dtype = low, high, shape, dtype
    spaces = types.SimpleNamespace(Box=_Box)
    class _Mode: NEXT_STEP = "next_step"
    class VectorEnv: pass
    vector = types.SimpleNamespace(VectorEnv=VectorEnv, AutoresetMode=_Mode)
    class EnvSpec:
        def __init__(self, **kw):
            self.__dict__.update(kw)
    envs = types.SimpleNamespace(registration=types.SimpleNamespace(EnvSpec=EnvSpec))
    """
)


class Package(unittest.TestCase):
    def test_exports(self):
        for name in valverl.__all__:
            self.assertTrue(hasattr(valverl, name), name)
        self.assertIn("pi", valverl.guide_types())
        self.assertIn("valve1", valverl.valves())

    def test_without_gymnasium_spaces_are_the_fallback_box(self):
        try:
            import gymnasium  # noqa: F401
        except ImportError:
            env = valverl.make("valve1")
            self.assertIsInstance(env.action_space, valverl.FallbackBox)
            self.assertFalse(valverl.HAVE_GYMNASIUM)
        else:
            self.assertTrue(valverl.HAVE_GYMNASIUM)

    def test_gym_ids_name_buildable_envs(self):
        ids = valverl.gym_ids()
        self.assertIn("valverl/Valve1-v0", ids)
        self.assertIn("valverl/Arx-v0", ids)
        for gym_id, kwargs in ids.items():
            with self.subTest(id=gym_id):
                env = valverl.envs.make(**kwargs)
                env.reset(seed=0)
                venv = valverl.envs.make_vec(num_envs=2, **kwargs)
                self.assertEqual(venv.reset(seed=0)[0].shape[0], 2)

    def test_import_registers_with_gymnasium(self):
        tmp = tempfile.mkdtemp(prefix="valverl_gym_")
        os.makedirs(os.path.join(tmp, "gymnasium"), exist_ok=True)
        with open(os.path.join(tmp, "gymnasium", "__init__.py"), "w") as f:
            f.write(STAND_IN)
        code = textwrap.dedent(
            """
            import gymnasium, valverl, importlib
            ids = {i for i, _ in gymnasium.calls}
            assert ids == set(valverl.gym_ids()), ids
            for i, kw in gymnasium.calls:
                mod, fn = kw["entry_point"].split(":")
                assert callable(getattr(importlib.import_module(mod), fn))
                mod, fn = kw["vector_entry_point"].split(":")
                assert callable(getattr(importlib.import_module(mod), fn))
            env = valverl.make("valve1")
            assert isinstance(env, gymnasium.Env)
            print(len(ids))
            """
        )
        path = os.pathsep.join([tmp, os.path.dirname(os.path.dirname(valverl.__file__))])
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": path})
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(int(p.stdout), len(valverl.gym_ids()))


if __name__ == "__main__":
    unittest.main()
