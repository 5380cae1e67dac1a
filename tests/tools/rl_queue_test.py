#!/usr/bin/python3
"""tools/rl_queue.py with the real driver on the synthetic environment: the runs it makes on two
cores, one process a run, equal those of one `--repeats 2` process per encoder, line for line
(but the clock fields); a run begun by `--seed 0 --repeats 2` and stopped is resumed with that
seed; a free core takes a begun run first, then the learners' runs by seed, then the
references'; a run that fails is not taken again and the queue says what is not finished.

    rl_queue_test.py DRIVER WEIGHTS"""
import json
import os
import subprocess
import sys
import tempfile

driver, weights = sys.argv[1], sys.argv[2]
queue = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_queue.py")
common = ["--environment", "synthetic", "--preset", "tiny", "--episodes", "3", "--no-plot"]
CLOCK = ("wall_s", "learner_s")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def rl(out, *extra):
    result = subprocess.run([driver, "rl", *common, "--out", out, "--weights", weights, *extra],
                            capture_output=True, text=True)
    check(result.returncode == 0, f"driver rl {' '.join(extra)}: {result.stderr[-2000:]}")


def lines(path):
    with open(path) as f:
        return [{k: v for k, v in json.loads(line).items() if k not in CLOCK} for line in f]


with tempfile.TemporaryDirectory() as tmp:
    reference, queued = os.path.join(tmp, "reference"), os.path.join(tmp, "queued")
    rl(reference, "--encoder", "pretrained", "baseline", "random", "--repeats", "2")
    # baseline seed 0 finished, seed 1 begun by `--seed 0 --repeats 2` and stopped after episode 1.
    rl(queued, "--encoder", "baseline", "--repeats", "1")
    rl(queued, "--encoder", "baseline", "--seed", "0", "--repeats", "2", "--resume",
       "--stop-after-episode", "1")

    result = subprocess.run(
        [sys.executable, queue, "--driver", driver, "--out", queued, "--workers", "2",
         "--plan", "random:2", "baseline:2", "pretrained:2", "--episodes", "3",
         "--weights", f"pretrained={weights}", f"baseline={weights}", f"random={weights}",
         "--", "--environment", "synthetic", "--preset", "tiny", "--no-plot"],
        capture_output=True, text=True)
    log = result.stdout + result.stderr
    check(result.returncode == 0, f"rl_queue failed:\n{log[-3000:]}")
    for run in ("pretrained-seed0", "pretrained-seed1", "baseline-seed0", "baseline-seed1",
                "random-seed0", "random-seed1"):
        for name in ("log.jsonl", "trajectory.jsonl"):
            mine, theirs = (lines(os.path.join(d, run, name)) for d in (queued, reference))
            check(len(mine) == 3 and mine == theirs, f"{run}/{name} differs from one process's")
    check("baseline-seed1 from episode 1 of 3" in log and
          "resuming" in log and "baseline-seed1 after episode 1" in log,
          f"baseline-seed1 was not resumed from its checkpoint:\n{log[-3000:]}")
    check("baseline-seed0 from episode" not in log, "a finished run was taken")
    # The begun run first (baseline-seed1, though it has the least left), then the learner's fresh
    # runs by seed, then the references (all 3 episodes at the same rate: the plan, which lists
    # random first, only breaks ties).
    starts = [line.split(": ")[2].split(" ")[0] for line in log.splitlines()
              if line.startswith("rl_queue: core") and " from episode " in line]
    check(starts == ["baseline-seed1", "pretrained-seed0", "pretrained-seed1", "random-seed0",
                     "random-seed1"], f"order of the runs taken: {starts}\n{result.stdout}")
    check("rl_queue: started: 6 runs on 2 cores, 1 finished" in log and "every run finished" in log,
          "the queue did not say how it started and that it finished")

    # A run whose driver fails is not taken again; the queue fails and names it.
    result = subprocess.run(
        [sys.executable, queue, "--driver", driver, "--out", os.path.join(tmp, "bad"),
         "--workers", "2", "--plan", "pretrained:1", "--episodes", "3",
         "--weights", "pretrained=" + os.path.join(tmp, "no-such-weights.json"), "--", *common],
        capture_output=True, text=True)
    log = result.stdout + result.stderr
    check(result.returncode == 1 and log.count("pretrained-seed0 from episode") == 1 and
          "not finished: pretrained-seed0" in log, f"a failing run:\n{log[-2000:]}")
print("rl_queue: OK")
