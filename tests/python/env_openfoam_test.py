"""perceptfoam (the Python module) on the real solver: one reset and two steps of the tiny task
(small mesh, 2 developed units, 1-unit moves), checked against the samples overPimpleDyMFoam wrote.

Run: PYTHONPATH=build/python /usr/bin/python3 tests/python/env_openfoam_test.py [WORK_DIR]
"""

import glob
import os
import shutil
import sys
import unittest

import numpy as np

import perceptfoam

WORK = sys.argv.pop(1) if len(sys.argv) > 1 else "/tmp/perceptfoam-python-openfoam"


def solver_samples(flow):
    """Every sample line of the solver's samples.dat files, by time (the later start wins)."""
    rows = {}
    files = sorted(glob.glob(os.path.join(flow, "postProcessing", "agentTaps", "*", "samples.dat")),
                   key=lambda f: float(os.path.basename(os.path.dirname(f))))
    for path in files:
        with open(path) as f:
            for line in f:
                if not line.startswith("#") and line.strip():
                    values = np.array(line.split(), dtype=float)
                    rows[round(values[0] * 10)] = values
    return rows


class RealSolver(unittest.TestCase):
    def test_two_steps_agree_with_the_solvers_samples(self):
        shutil.rmtree(WORK, ignore_errors=True)
        with perceptfoam.make({"environment": "openfoam", "out": WORK, "preset": "tiny"}) as env:
            self.assertEqual(env.observation_space.shape, (10, 200))
            obs0, info0 = env.reset()
            self.assertEqual(obs0.shape, (10, 200))
            self.assertAlmostEqual(info0["time"], 2.0)
            steps = [env.step([1.0, 1.0]), env.step([-1.0, -1.0])]
            rows = solver_samples(os.path.join(env.folder, "flow"))

        t = 2.0
        for obs, reward, terminated, truncated, info in steps:
            self.assertTrue(np.all(np.isfinite(obs)))
            self.assertFalse(terminated)
            self.assertEqual(reward, -info["cd"])
            self.assertGreater(info["samples"], 0)
            self.assertAlmostEqual(info["time"], t + info["duration"], places=6)
            self.assertAlmostEqual(info["y"], info["y_target"], places=9)
            # The move's mean Cd and its last window are the solver's own numbers.
            move = [rows[k] for k in range(round(t * 10) + 1, round(info["time"] * 10) + 1)]
            self.assertEqual(len(move), info["samples"])
            self.assertAlmostEqual(info["cd"], np.mean([r[3] for r in move]), places=9)
            self.assertAlmostEqual(info["cl"], np.mean([r[4] for r in move]), places=9)
            np.testing.assert_allclose(obs[-1], move[-1][7:], rtol=1e-6, atol=1e-6)
            self.assertAlmostEqual(move[-1][1], info["y"], places=6)  # the solver's agent y
            t = info["time"]
        # tiny: posMax 0.2, a_pos +1 goes the whole way out (from y = 0: the +y side), -1 back
        # to the centreline.
        self.assertAlmostEqual(steps[0][4]["y_target"], 0.2)
        self.assertAlmostEqual(steps[1][4]["y_target"], 0.0)
        self.assertFalse(steps[0][3])
        self.assertTrue(steps[1][3])  # tiny has 2 actions an episode


if __name__ == "__main__":
    unittest.main(verbosity=2)
