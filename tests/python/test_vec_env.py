"""make_vec: all envs stepped in one call, next-step autoreset, env i = eval --seed S+i."""

import unittest

import numpy as np

from common import eval_json

import valverl


class VecEnv(unittest.TestCase):
    def test_shapes_dtypes_and_spaces(self):
        venv = valverl.make_vec("valve1", 3)
        self.assertEqual(venv.num_envs, 3)
        self.assertEqual(venv.single_observation_space.shape, (4,))
        self.assertEqual(venv.single_action_space.shape, (1,))
        self.assertEqual(venv.observation_space.shape, (3, 4))
        self.assertEqual(venv.action_space.shape, (3, 1))
        obs, info = venv.reset(seed=0)
        self.assertEqual(obs.shape, (3, 4))
        self.assertEqual(obs.dtype, np.float32)
        obs, rew, term, trunc, info = venv.step(np.full((3, 1), 0.3, np.float32))
        self.assertEqual(rew.shape, (3,))
        self.assertEqual(rew.dtype, np.float64)
        self.assertEqual(term.dtype, np.bool_)
        self.assertEqual(trunc.dtype, np.bool_)
        for key in ("reference", "angle", "error", "clamped"):
            self.assertEqual(info[key].shape, (3,))
            self.assertTrue(info["_" + key].all())
        venv.step(np.full(3, 0.3))  # (n,) is accepted too
        with self.assertRaises(ValueError):
            venv.step(np.zeros((2, 1)))
        with self.assertRaises(ValueError):
            venv.step(np.array([0.1, np.nan, 0.2]))

    def test_env_i_runs_the_single_env_seeded_s_plus_i(self):
        n, steps, seed = 3, 25, 40
        venv = valverl.make_vec("valve1", n, episode_steps=10)
        singles = [valverl.make("valve1", episode_steps=10) for _ in range(n)]
        vobs, _ = venv.reset(seed=seed)
        sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
        rng = np.random.default_rng(0)
        pending = [False] * n
        resets = 0
        for t in range(steps):
            actions = rng.uniform(0, 0.8, size=(n, 1)).astype(np.float32)
            vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
            for i, e in enumerate(singles):
                if pending[i]:  # next-step autoreset: action ignored, reset obs, reward 0
                    o, _ = e.reset()
                    r, te, tr = 0.0, False, False
                    self.assertFalse(vinfo["_reference"][i])
                    pending[i] = False
                    resets += 1
                else:
                    o, r, te, tr, info = e.step(actions[i])
                    self.assertEqual(vinfo["error"][i], info["error"])
                    pending[i] = te or tr
                np.testing.assert_array_equal(vobs[i], o)
                self.assertEqual(vrew[i], r)
                self.assertEqual(vtrunc[i], tr)
                self.assertEqual(vterm[i], te)
        # 10-step episodes: ended at steps 10 and 21, reset at steps 11 and 22.
        self.assertEqual(resets, 2 * n)

    def test_pi_on_every_env_gives_evals_mse_per_seed(self):
        n, episodes, seed = 4, 2, 20
        venv = valverl.make_vec("valve1", n, dtype=np.float64, schedule="5s")
        pi = valverl.guide("pi", venv)
        obs, _ = venv.reset(seed=seed)
        tallies = [valverl.EvalTally() for _ in range(n)]
        sq, cost, steps, done = np.zeros(n), np.zeros(n), np.zeros(n, int), np.zeros(n, int)
        pending = np.zeros(n, bool)
        while (done < episodes).any():
            obs, rew, term, trunc, info = venv.step(pi(obs))
            for i in range(n):
                if pending[i]:
                    pending[i] = False
                    continue
                if done[i] >= episodes:
                    continue
                sq[i] += info["error"][i] * info["error"][i]
                cost[i] += -rew[i]
                steps[i] += 1
                if term[i] or trunc[i]:
                    tallies[i].add_episode(sq[i], cost[i], int(steps[i]))
                    sq[i] = cost[i] = steps[i] = 0
                    done[i] += 1
                    pending[i] = True
        for i in range(n):
            want = eval_json("--controller", "pi", "--schedule", "5s", "--episodes", episodes,
                             "--seed", seed + i)
            self.assertEqual(repr(tallies[i].result()["mse"]), repr(want["mse"]), i)

    def test_seed_list_and_continuation(self):
        venv = valverl.make_vec("valve1", 2)
        a, _ = venv.reset(seed=[5, 9])
        b, _ = valverl.make_vec("valve1", 2).reset(seed=5)
        np.testing.assert_array_equal(a[0], b[0])
        self.assertFalse(np.array_equal(a[1], b[1]))
        with self.assertRaises(ValueError):
            venv.reset(seed=[1])


if __name__ == "__main__":
    unittest.main()
