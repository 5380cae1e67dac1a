"""perceptfoam (the Python module): an environment's life and its config file, on the synthetic
wake (seconds).

- close() and `with` release OUT/<name>/.perceptfoam.lock: make -> close -> make on the same name
  works (before, only garbage collection freed it); a closed environment refuses reset and step
  with an error saying it is closed; closing twice is harmless.
- make(path) reads the file as `driver` reads its config files: // and /* */ comments allowed;
  a missing file, invalid JSON and a JSON list are refused naming the file and what is wrong.

Run: PYTHONPATH=build/python /usr/bin/python3 tests/python/env_lifecycle_test.py
"""

import gc
import json
import os
import pathlib
import tempfile
import unittest

import perceptfoam


def synthetic(out, **fields):
    config = {"environment": "synthetic", "out": out, "developTime": 20, "window": 50}
    config.update(fields)
    return perceptfoam.make(config)


def lock_of(env):
    return os.path.join(env.folder, ".perceptfoam.lock")


class Lifecycle(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.out = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def test_close_releases_the_name_and_a_closed_env_refuses_reset_and_step(self):
        env = synthetic(self.out, name="a")
        env.reset(seed=0)
        env.step([0.0, 0.0])
        lock = lock_of(env)
        self.assertTrue(os.path.exists(lock))
        env.close()
        self.assertTrue(env.closed)
        self.assertFalse(os.path.exists(lock), "close() left the lock")
        # The same name at once, while `env` is still referenced (not garbage collected).
        again = synthetic(self.out, name="a")
        obs, info = again.reset()
        self.assertEqual(obs.shape, (50, 200))
        _, reward, _, _, _ = again.step([0.5, 0.0])
        self.assertLess(reward, 0)
        with self.assertRaisesRegex(RuntimeError, r"step\(\) on a closed environment \(.*a\)"):
            env.step([0.0, 0.0])
        with self.assertRaisesRegex(RuntimeError, r"reset\(\) on a closed environment"):
            env.reset()
        env.close()  # closing twice does nothing (nor does it free the new holder's lock)
        self.assertTrue(os.path.exists(lock_of(again)))
        again.close()
        self.assertFalse(os.path.exists(lock_of(again)))
        del env, again
        gc.collect()

    def test_with_releases_the_lock(self):
        with synthetic(self.out, name="w") as env:
            env.reset()
            self.assertTrue(os.path.exists(lock_of(env)))
            with self.assertRaisesRegex(RuntimeError, "is in use by pid"):
                synthetic(self.out, name="w")
        self.assertFalse(os.path.exists(lock_of(env)))
        with synthetic(self.out, name="w") as second:  # the same name, `env` still referenced
            second.reset()
        with self.assertRaisesRegex(RuntimeError, "closed environment"):
            env.step([0.0, 0.0])

    def test_close_before_any_reset(self):
        env = synthetic(self.out, name="c")
        env.close()
        self.assertFalse(os.path.exists(lock_of(env)))
        with self.assertRaisesRegex(RuntimeError, "closed environment"):
            env.reset()
        synthetic(self.out, name="c").close()


class ConfigFile(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def write(self, name, text):
        path = os.path.join(self.dir, name)
        with open(path, "w") as f:
            f.write(text)
        return path

    def test_comments_are_allowed_as_in_the_drivers_config_files(self):
        path = self.write("task.json", f"""// the synthetic wake, small
{{
  "environment": "synthetic",  // no solver
  "out": {json.dumps(self.dir)},
  /* short development */ "developTime": 20,
  "window": 50
}}
""")
        with perceptfoam.make(path, name="commented") as env:
            self.assertEqual(env.config["window"], 50)
            self.assertEqual(env.config["developTime"], 20)
            obs, _ = env.reset()
            self.assertEqual(obs.shape, (50, 200))
        with perceptfoam.make(pathlib.Path(path), name="as-path") as env:  # a pathlib.Path too
            self.assertEqual(env.config["window"], 50)

    def test_a_bad_value_in_a_file_is_named_by_the_file(self):
        path = self.write("bad-window.json", '{"environment": "synthetic", "window": -3}')
        with self.assertRaisesRegex(ValueError, r"bad-window\.json: field 'window' = -3"):
            perceptfoam.make(path, out=self.dir)

    def test_missing_malformed_and_list_files_name_the_file(self):
        missing = os.path.join(self.dir, "nope.json")
        with self.assertRaises(FileNotFoundError) as caught:
            perceptfoam.make(missing)
        self.assertIn("nope.json", str(caught.exception))
        self.assertIn("no such config file", str(caught.exception))
        broken = self.write("broken.json", '{"environment": "synthetic",, }')
        with self.assertRaisesRegex(ValueError, r"broken\.json: not valid JSON: .*line 1"):
            perceptfoam.make(broken)
        listed = self.write("list.json", '[{"environment": "synthetic"}]')
        with self.assertRaisesRegex(ValueError,
                                    r"list\.json: the configuration must be a JSON object of "
                                    r"fields .*not a JSON array"):
            perceptfoam.make(listed)
        with self.assertRaisesRegex(TypeError, "a dict of fields or the path of a JSON file, not "
                                               "a list"):
            perceptfoam.make([{"environment": "synthetic"}])


if __name__ == "__main__":
    unittest.main(verbosity=2)
