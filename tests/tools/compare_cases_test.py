#!/usr/bin/python3
"""tools/compare_cases.py on two fabricated CASE/samples.h5 whose answers are known by hand:
samples every 0.1 to t = 10 (reference) and to t = 9 (changed, which also lacks the sample at
t = 3); the reference's Cd is 1 and its |Cl| 0.1 but 0.9 at t = 3 (a sample only the reference
has, so no window may see it) and 0.3 at t = 5; the changed case's Cd is 1.02 and Cl -0.4.
With --from 2 --period 2 the windows end at 4, 6 and 8 (the changed case ends at 9)."""
import json
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np

TOOL = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "compare_cases.py")


def write_case(folder, times, cd, cl, interval=0.1):
    """A samples.h5 with the datasets and the manifest attribute of docs/formats.md."""
    os.makedirs(folder)
    n = len(times)
    with h5py.File(os.path.join(folder, "samples.h5"), "w") as f:
        f["time"] = np.asarray(times, dtype=np.float64)
        f["p"] = np.zeros((n, 4), dtype=np.float32)
        f["agent_y"] = np.zeros(n)
        f["agent_cd"] = np.asarray(cd, dtype=np.float64)
        f["agent_cl"] = np.asarray(cl, dtype=np.float64)
        for name in ("obstacle_y", "obstacle_cd", "obstacle_cl"):
            f[name] = np.full(n, np.nan)  # a single-cylinder case
        f.attrs["manifest"] = json.dumps({"config": {"sampleInterval": interval, "nTaps": 4}})


def run(*args):
    return subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


with tempfile.TemporaryDirectory() as tmp:
    reference, changed = os.path.join(tmp, "reference"), os.path.join(tmp, "changed")
    times = [k * 0.1 for k in range(1, 101)]
    reference_cl = [0.9 if k == 30 else 0.3 if k == 50 else 0.1 for k in range(1, 101)]
    write_case(reference, times, [1.0] * 100, reference_cl)
    changed_indices = [k for k in range(1, 91) if k != 30]
    write_case(changed, [k * 0.1 for k in changed_indices], [1.02] * len(changed_indices),
               [-0.4] * len(changed_indices))

    result = run(reference, changed, "--from", "2", "--period", "2")
    check(result.returncode == 0, f"exit status {result.returncode}: {result.stderr}")
    check("common last sample t = 9.0" in result.stdout, result.stdout)
    # window -> (samples, mean Cd ref, changed, diff, max|Cl| ref, changed), as printed
    windows = {line[:18]: line[18:].replace("(period alone)", "").split()
               for line in result.stdout.splitlines() if line.startswith("(")}
    expected = {
        "(   2.00,    4.00]": ["19", "1.0000", "1.0200", "+2.00%", "0.100", "0.400"],
        "(   2.00,    6.00]": ["39", "1.0000", "1.0200", "+2.00%", "0.300", "0.400"],
        "(   4.00,    6.00]": ["20", "1.0000", "1.0200", "+2.00%", "0.300", "0.400"],
        "(   2.00,    8.00]": ["59", "1.0000", "1.0200", "+2.00%", "0.300", "0.400"],
        "(   6.00,    8.00]": ["20", "1.0000", "1.0200", "+2.00%", "0.100", "0.400"],
    }
    check(windows == expected, f"windows\n{result.stdout}")

    # A case folder without samples.h5 is named, with the command that writes it.
    empty = os.path.join(tmp, "not-run")
    os.makedirs(empty)
    result = run(reference, empty, "--from", "2", "--period", "2")
    check(result.returncode != 0, "a case without samples.h5 must fail")
    check(os.path.join(empty, "samples.h5") in result.stderr
          and f"driver simulate --case {empty}" in result.stderr, result.stderr)

    # Cases sampled at different intervals cannot be paired sample by sample.
    coarse = os.path.join(tmp, "coarse")
    write_case(coarse, [k * 0.2 for k in range(1, 51)], [1.0] * 50, [0.1] * 50, interval=0.2)
    result = run(reference, coarse, "--from", "2", "--period", "2")
    check(result.returncode != 0 and "sample intervals differ" in result.stderr, result.stderr)
print("compare_cases: all checks passed")
