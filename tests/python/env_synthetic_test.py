"""perceptfoam (the Python module) on the synthetic wake: Gymnasium's API, determinism, the
config's errors, and a numpy policy-gradient loop that learns the known answer.

The synthetic wake (driver/fluid/synthetic_environment.hpp) has a known optimum for a policy that
ignores the state: cross to |y| = 0.65 (a_pos = 0.3 with posMax 1) at speed 0.35, mean Cd 0.3656
plus a wiggle. REINFORCE from a_pos = -0.6 (|y| = 0.2, Cd ~0.47) must get there; the same loop with
a learning rate of 0 (the control: same draws, no updates) must not.

It is the task `driver rl` plays: the rewards of a `driver rl --encoder random` run's actions,
replayed here from the same developed flow, are the run's own.

Run: PYTHONPATH=build/python /usr/bin/python3 tests/python/env_synthetic_test.py build/driver/driver
"""

import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

import perceptfoam

DRIVER = sys.argv.pop(1) if len(sys.argv) > 1 else "build/driver/driver"

STATE_BLIND_OPTIMUM_CD = 0.35 + 0.5 * 0.25**2 / 2  # crossing to |y| = 0.65 at speed 0.35
OPTIMUM_A_POS = 2 * 0.65 / 1.0 - 1                  # posMax 1 (preset paperSmall)


def synthetic(out, **fields):
    config = {"environment": "synthetic", "out": out, "developTime": 20, "window": 50}
    config.update(fields)
    return perceptfoam.make(config)


class Api(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.env = synthetic(self.tmp.name)

    def tearDown(self):
        self.env.close()
        self.tmp.cleanup()

    def test_spaces_and_first_state(self):
        self.assertEqual(self.env.observation_space.shape, (50, 200))
        self.assertEqual(self.env.action_space.shape, (2,))
        obs, info = self.env.reset(seed=3)
        self.assertEqual(obs.shape, (50, 200))
        self.assertEqual(obs.dtype, np.float32)
        self.assertTrue(self.env.observation_space.contains(obs))
        self.assertAlmostEqual(info["time"], 20.0)
        self.assertEqual(info["y"], 0.0)
        # The synthetic taps: p_i = 0.6 cos(theta_i) + ... at y = 0, so the front tap leads.
        self.assertGreater(obs[-1, 0], 0.3)
        self.assertLess(obs[-1, 100], -0.3)

    def test_step_signatures_info_and_truncation(self):
        obs0, _ = self.env.reset(seed=0)
        for k in range(self.env.actions_per_episode):
            obs, reward, terminated, truncated, info = self.env.step(self.env.action_space.sample())
            self.assertEqual(obs.shape, (50, 200))
            self.assertFalse(terminated)
            self.assertEqual(truncated, k + 1 == self.env.actions_per_episode)
            self.assertEqual(reward, -info["cd"])  # the paper's reward: minus the mean Cd
            self.assertEqual(info["reward_parts"]["drag"], info["cd"])
            self.assertAlmostEqual(info["y"], info["y_target"])
            self.assertGreaterEqual(info["duration"], 1.0 - 1e-9)  # minMoveTime
            self.assertEqual(info["samples"], round(info["duration"] / 0.1))
            self.assertTrue(0.3 < info["cd"] < 1.0, info["cd"])
        # The window slid: its newest frames are the last move's.
        self.assertFalse(np.array_equal(obs, obs0))
        with self.assertRaisesRegex(RuntimeError, "call reset"):
            self.env.step([0, 0])
        # A later reset goes on where the flow is (the episodes of a continuing simulation).
        obs1, info1 = self.env.reset()
        self.assertTrue(np.array_equal(obs1, obs))
        self.assertAlmostEqual(info1["time"], info["time"])

    def test_restore_replays_the_same_episode(self):
        actions = np.random.default_rng(7).uniform(-1, 1, (10, 2))

        def episode(options):
            obs, _ = self.env.reset(options=options)
            rewards = [self.env.step(a)[1] for a in actions]
            return obs, rewards

        obs_a, rewards_a = episode({"restore": True})
        obs_b, rewards_b = episode({"restore": True})
        self.assertTrue(np.array_equal(obs_a, obs_b))
        self.assertEqual(rewards_a, rewards_b)
        _, rewards_c = episode(None)  # from where the flow is now: another wake phase
        self.assertNotEqual(rewards_a, rewards_c)

    def test_bad_actions(self):
        self.env.reset()
        with self.assertRaisesRegex(ValueError, "2 finite numbers"):
            self.env.step([0.0])
        with self.assertRaisesRegex(ValueError, "2 finite numbers"):
            self.env.step([np.nan, 0.0])


class Config(unittest.TestCase):
    def test_errors_name_the_field_and_range(self):
        with tempfile.TemporaryDirectory() as out:
            with self.assertRaisesRegex(ValueError, r"'window' = -3 is out of range \[2, 10000\]"):
                synthetic(out, window=-3)
            with self.assertRaisesRegex(ValueError, "environment: 'lbm' .allowed: openfoam, synthetic"):
                synthetic(out, environment="lbm")
            with self.assertRaisesRegex(ValueError, "preset: 'huge'"):
                synthetic(out, preset="huge")
            with self.assertRaisesRegex(ValueError, "'window' = 50 frames needs developTime >= 5"):
                synthetic(out, developTime=2)

    def test_config_file_reward_and_folders(self):
        with tempfile.TemporaryDirectory() as out:
            path = os.path.join(out, "task.json")
            with open(path, "w") as f:
                json.dump({"environment": "synthetic", "out": out, "developTime": 20, "window": 50,
                           "reward": "station_keeping", "stationY": 0.4}, f)
            with perceptfoam.make(path, name="a") as env:
                self.assertEqual(env.config["reward"], "station_keeping")
                env.reset()
                _, reward, _, _, info = env.step([1.0, 0.0])  # to |y| = 1, away from 0.4
                parts = info["reward_parts"]
                self.assertAlmostEqual(reward, -(parts["drag"] + parts["station"]))
                self.assertGreater(parts["station"], 0.05)
                # Two environments share the developed flow, each in its own folder; a second
                # one in the same folder is refused while the first lives.
                with self.assertRaisesRegex(RuntimeError, "is in use by pid"):
                    perceptfoam.make(path, name="a")
                with perceptfoam.make(path, name="b") as other:
                    obs_b, _ = other.reset()
                    obs_a, _ = env.reset(options={"restore": True})
                    self.assertTrue(np.array_equal(obs_a, obs_b))
                self.assertTrue(os.path.isdir(os.path.join(out, "developed")))
                with open(os.path.join(env.folder, "task.json")) as f:
                    self.assertEqual(json.load(f)["environment"], "synthetic")


class SameTaskAsDriverRl(unittest.TestCase):
    def test_driver_rls_actions_score_the_same_here(self):
        with tempfile.TemporaryDirectory() as out:
            config = os.path.join(out, "rl.json")
            with open(config, "w") as f:
                json.dump({"developTime": 20, "window": 50, "episodes": 2}, f)
            subprocess.run([DRIVER, "rl", "--environment", "synthetic", "--preset", "paperSmall",
                            "--config", config, "--encoder", "random", "--out", out, "--no-plot"],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            with open(os.path.join(out, "random-seed0", "log.jsonl")) as f:
                episodes = [json.loads(line) for line in f]
            self.assertEqual(len(episodes), 2)
            # Its developed flow is reused (same mesh, Re, developTime, window), not made again.
            developed = os.path.join(out, "developed", "developed.json")
            made = os.stat(developed).st_mtime_ns
            with synthetic(out) as env:
                env.reset()
                self.assertEqual(os.stat(developed).st_mtime_ns, made)
                for episode in episodes:
                    for action, logged in zip(episode["actions"], episode["rewards"]):
                        x1 = 2 * (action["a_vel"] - 0.2) / (0.4 - 0.2) - 1  # velMin, velMax
                        _, reward, _, truncated, info = env.step([action["a_pos"], x1])
                        self.assertAlmostEqual(reward, logged, places=12)
                        self.assertAlmostEqual(info["y_target"], action["y_target"], places=12)
                        self.assertAlmostEqual(info["time"], action["t_end"], places=9)
                    self.assertTrue(truncated)
                    env.reset()  # the next episode goes on from here, as driver rl's does


def reinforce(env, learning_rate, episodes=80, seed=0):
    """Gaussian policy over (a_pos, a_vel) that ignores the state; REINFORCE with a per-episode
    mean-reward baseline. Returns the final mean and the mean Cd of each episode."""
    rng = np.random.default_rng(seed)
    mean = np.array([-0.6, 0.0])
    std = 0.3
    env.reset(options={"restore": True})
    curve = []
    for _ in range(episodes):
        actions, rewards, cds = [], [], []
        truncated = False
        while not truncated:
            a = mean + std * rng.standard_normal(2)
            _, reward, _, truncated, info = env.step(a)
            actions.append(a), rewards.append(reward), cds.append(info["cd"])
        advantage = np.array(rewards) - np.mean(rewards)
        score = (np.array(actions) - mean) / std**2  # d log pi / d mean
        mean = mean + learning_rate * (advantage[:, None] * score).mean(axis=0)
        curve.append(np.mean(cds))
        env.reset()
    return mean, curve


def deterministic_cd(env, mean, episodes=3):
    env.reset(options={"restore": True})
    cds = []
    for _ in range(episodes):
        truncated = False
        while not truncated:
            _, _, _, truncated, info = env.step(mean)
            cds.append(info["cd"])
        env.reset()
    return float(np.mean(cds))


class Learning(unittest.TestCase):
    def test_policy_gradient_finds_the_known_optimum_and_the_control_does_not(self):
        with tempfile.TemporaryDirectory() as out:
            with synthetic(out) as env:
                learned, curve = reinforce(env, learning_rate=1.0)
                control, control_curve = reinforce(env, learning_rate=0.0)
                learned_cd = deterministic_cd(env, learned)
                control_cd = deterministic_cd(env, control)
        print(f"learned mean {learned}, Cd {learned_cd:.4f}; control mean {control}, "
              f"Cd {control_cd:.4f}; state-blind optimum {STATE_BLIND_OPTIMUM_CD:.4f} "
              f"at a_pos {OPTIMUM_A_POS:.2f}", file=sys.stderr)
        self.assertTrue(np.array_equal(control, [-0.6, 0.0]))
        # The drag is flat near the optimum (0.005 at 0.2 off it): the a_pos the draws reach varies.
        self.assertLess(abs(learned[0] - OPTIMUM_A_POS), 0.25)
        self.assertLess(learned_cd, control_cd - 0.05)
        self.assertLess(abs(learned_cd - STATE_BLIND_OPTIMUM_CD), 0.015)
        self.assertLess(np.mean(curve[-10:]), np.mean(control_curve[-10:]) - 0.03)


if __name__ == "__main__":
    unittest.main(verbosity=2)
