#!/usr/bin/python3
"""tools/rl_fork_state.py on a fabricated run folder: the developed state it writes holds the
checkpoint's time, agent y and pressure window under the sibling developed flow's key, its case
keeps only the checkpoint's time folder (and 0/), not the others nor the run's lock; bad input
(no checkpoint, no time folder for its time, an OUT that exists) is refused with the file named
and nothing written."""
import json
import os
import subprocess
import sys
import tempfile

tool = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_fork_state.py")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def fork(run, out):
    return subprocess.run([sys.executable, tool, run, out], capture_output=True, text=True)


def touch(path, text="x"):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)


with tempfile.TemporaryDirectory() as tmp:
    campaign = os.path.join(tmp, "campaign")
    key = {"Re": 100.0, "developTime": 150.0, "environment": "openfoam", "mesh": "small",
           "window": 2}
    touch(os.path.join(campaign, "developed", "developed.json"),
          json.dumps({"key": key, "time": 150.0, "agentY": 0.0, "frames": [[0.0], [0.0]]}))
    run = os.path.join(campaign, "baseline-seed3")
    frames = [[0.25, -0.5], [0.125, 0.75]]
    touch(os.path.join(run, "checkpoint.json"),
          json.dumps({"envs": [{"time": 1615.5, "agentY": -0.0625, "frames": frames}]}))
    case = os.path.join(run, "env0")
    for name in ("0/U", "1605.5/U", "1615.5/U", "1615.5/p", "system/controlDict",
                 "constant/dynamicMeshDict", "commands", ".perceptfoam.lock",
                 ".perceptfoam.lock.tmp.123.4567.0.node12"):
        touch(os.path.join(case, name), name)

    out = os.path.join(tmp, "hold")
    result = fork(run, out)
    check(result.returncode == 0, f"rl_fork_state failed: {result.stderr}")
    with open(os.path.join(out, "developed", "developed.json")) as f:
        state = json.load(f)
    check(state == {"key": key, "time": 1615.5, "agentY": -0.0625, "frames": frames},
          f"developed.json {state}")
    copied = os.path.join(out, "developed", "case")
    check(sorted(os.listdir(copied)) == ["0", "1615.5", "commands", "constant", "system"],
          f"case holds {sorted(os.listdir(copied))}")
    with open(os.path.join(copied, "1615.5", "p")) as f:
        check(f.read() == "1615.5/p", "the time folder's fields are copied")

    # An OUT that exists: refused, not overwritten.
    again = fork(run, out)
    check(again.returncode != 0 and "exists already" in again.stderr, f"second fork: {again}")

    # No time folder for the checkpoint's time: refused with the case named, nothing written.
    with open(os.path.join(run, "checkpoint.json"), "w") as f:
        json.dump({"envs": [{"time": 1620.0, "agentY": 0.0, "frames": frames}]}, f)
    other = os.path.join(tmp, "other")
    bad = fork(run, other)
    check(bad.returncode != 0 and "no time folder" in bad.stderr and case in bad.stderr,
          f"missing time folder: {bad.stderr}")
    check(not os.path.exists(other), "a refused fork wrote its OUT")

    # No checkpoint: refused with the file named.
    os.remove(os.path.join(run, "checkpoint.json"))
    missing = fork(run, other)
    check(missing.returncode != 0 and "checkpoint.json: missing" in missing.stderr,
          f"missing checkpoint: {missing.stderr}")

print("rl_fork_state: OK")
