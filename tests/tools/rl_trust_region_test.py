#!/usr/bin/python3
"""tools/rl_trust_region.py on fabricated logs: block medians pooled over the learners' updates,
the references (no approx_kl) left out, and the largest update named."""
import json
import os
import subprocess
import sys
import tempfile

TOOL = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_trust_region.py")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


with tempfile.TemporaryDirectory() as runs:
    # Two learners of 4 episodes, blocks of 2: KL 0.001-0.004 and 0.01-0.04; a reference.
    for name, scale in (("baseline-seed0", 0.001), ("pretrained-seed0", 0.01)):
        os.makedirs(os.path.join(runs, name))
        with open(os.path.join(runs, name, "log.jsonl"), "w") as f:
            for e in range(1, 5):
                f.write(json.dumps({"episode": e, "approx_kl": scale * e,
                                    "clip_fraction": 0.1 * e}) + "\n")
    os.makedirs(os.path.join(runs, "random-seed0"))
    with open(os.path.join(runs, "random-seed0", "log.jsonl"), "w") as f:
        f.write(json.dumps({"episode": 1, "mean_cd": 1.0}) + "\n")
    out = os.path.join(runs, "trust.json")
    done = subprocess.run([sys.executable, TOOL, runs, "--blocks", "2", "--json", out],
                          capture_output=True, text=True)
    check(done.returncode == 0, done.stderr)
    result = json.load(open(out))
    check(result["runs"] == ["baseline-seed0", "pretrained-seed0"], result["runs"])
    first, second = result["blocks"]
    # Block 1: KL 0.001, 0.002, 0.01, 0.02 -> median 0.006; clip 0.1, 0.2, 0.1, 0.2 -> 0.15.
    check(abs(first["median_approx_kl"] - 0.006) < 1e-12, first)
    check(abs(first["median_clip_fraction"] - 0.15) < 1e-12, first)
    check(abs(second["median_approx_kl"] - 0.017) < 1e-12, second)  # 0.003 0.004 0.03 0.04
    check(result["largest"] == {"run": "pretrained-seed0", "episode": 4, "approx_kl": 0.04,
                                "clip_fraction": 0.4}, result["largest"])
    empty = subprocess.run([sys.executable, TOOL, os.path.join(runs, "random-seed0")],
                           capture_output=True, text=True)
    check(empty.returncode != 0 and "no learner" in empty.stderr, empty.stderr)
print("rl_trust_region: ok")
