#!/usr/bin/python3
"""tools/rl_calibration.py on fabricated logs whose answers are known by hand: the time-weighted
levels of each mesh over the medium run's episodes only, their ratio, the paired difference and
its t interval, the pressure-only levels, each mesh's stationary / random, the 5% reading, moves
that differ between the meshes flagged, and a small run shorter than the medium one refused."""
import json
import os
import subprocess
import sys
import tempfile

from scipy import stats

tool = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_calibration.py")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def write_run(out, arm, episodes, shift=0.0):
    """episodes: (duration, mean Cd, pressure Cd) per episode, one move each to y = 0.5 (plus
    shift), from t = 150."""
    folder = os.path.join(out, f"{arm}-seed0")
    os.makedirs(folder)
    t = 150.0
    with open(os.path.join(folder, "log.jsonl"), "w") as f:
        for k, (duration, cd, pressure) in enumerate(episodes, start=1):
            f.write(json.dumps({"episode": k, "t_start": t, "t_end": t + duration, "mean_cd": cd,
                                "mean_cd_pressure": pressure,
                                "actions": [{"y_target": 0.5 + shift, "t_end": t + duration}]})
                    + "\n")
            t += duration


def run(*args):
    return subprocess.run([sys.executable, tool, *args], capture_output=True, text=True)


with tempfile.TemporaryDirectory() as tmp:
    medium, small = os.path.join(tmp, "medium"), os.path.join(tmp, "small")
    # Stationary: two 10-unit episodes on the medium mesh (0.60, 0.62); the small run has a third
    # episode (0.90), which is left out: small = (0.58 + 0.60) / 2 = 0.59.
    write_run(medium, "stationary", [(10, 0.60, 0.40), (10, 0.62, 0.42)])
    write_run(small, "stationary", [(10, 0.58, 0.38), (10, 0.60, 0.40), (10, 0.90, 0.9)])
    # Random: episodes of 10 and 30 units: medium (1.0 * 10 + 1.2 * 30) / 40 = 1.15, small
    # (1.0 * 10 + 1.0 * 30) / 40 = 1.0.
    write_run(medium, "random", [(10, 1.0, 0.7), (30, 1.2, 0.8)])
    write_run(small, "random", [(10, 1.0, 0.7), (30, 1.0, 0.7)])

    figure = os.path.join(tmp, "c.png")
    result = run(medium, small, "--json", os.path.join(tmp, "c.json"), "--figure", figure)
    check(result.returncode == 0, f"rl_calibration failed: {result.stderr}")
    with open(figure, "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", "--figure writes a PNG")
    with open(os.path.join(tmp, "c.json")) as f:
        c = json.load(f)
    rows = {r["arm"]: r for r in c["references"]}
    s = rows["stationary"]
    check(s["episodes"] == 2 and s["t"] == [150.0, 170.0] and s["same_moves"], f"stationary {s}")
    check(abs(s["cd"]["medium"] - 0.61) < 1e-12 and abs(s["cd"]["small"] - 0.59) < 1e-12,
          f"stationary levels {s['cd']}")
    check(abs(s["cd"]["ratio"] - 0.61 / 0.59) < 1e-12, f"stationary ratio {s['cd']['ratio']}")
    d = s["cd"]["paired_difference"]
    # Both differences are 0.02: mean 0.02, zero spread, so the interval is the point.
    check(abs(d["mean"] - 0.02) < 1e-12 and abs(d["ci95"][0] - 0.02) < 1e-12 and
          abs(d["ci95"][1] - 0.02) < 1e-12, f"stationary paired difference {d}")
    check(abs(s["pressure"]["medium"] - 0.41) < 1e-12 and
          abs(s["pressure"]["small"] - 0.39) < 1e-12, f"stationary pressure {s['pressure']}")

    r = rows["random"]
    check(abs(r["cd"]["medium"] - 1.15) < 1e-12 and abs(r["cd"]["small"] - 1.0) < 1e-12,
          f"random levels {r['cd']}")
    d = r["cd"]["paired_difference"]
    half = stats.t.ppf(0.975, 1) * 0.2 / 2 ** 0.5 / 2 ** 0.5  # differences 0 and 0.2: sd 0.1414
    check(abs(d["mean"] - 0.1) < 1e-12 and abs(d["ci95"][1] - (0.1 + half)) < 1e-9,
          f"random paired difference {d} (half width {half})")
    check(abs(c["meshes"]["medium"]["stationary_over_random"] - 0.61 / 1.15) < 1e-12 and
          abs(c["meshes"]["small"]["stationary_over_random"] - 0.59) < 1e-12,
          f"meshes {c['meshes']}")
    # Stationary 1.034 is within 5%, random 1.15 is not.
    check(c["within_5_percent"] is False and "within 5%: no" in result.stdout, "the 5% reading")

    # Other moves on the small mesh: flagged, not hidden.
    other = os.path.join(tmp, "other")
    write_run(other, "stationary", [(10, 0.60, 0.40), (10, 0.62, 0.42)], shift=0.1)
    write_run(other, "random", [(10, 1.0, 0.7), (30, 1.0, 0.7)])
    result = run(medium, other, "--json", os.path.join(tmp, "o.json"))
    with open(os.path.join(tmp, "o.json")) as f:
        flagged = {r["arm"]: r["same_moves"] for r in json.load(f)["references"]}
    check(flagged == {"stationary": False, "random": True}, f"same_moves {flagged}")

    # A small run shorter than the medium one: refused, named.
    short = os.path.join(tmp, "short")
    write_run(short, "stationary", [(10, 0.6, 0.4)])
    write_run(short, "random", [(10, 1.0, 0.7), (30, 1.0, 0.7)])
    bad = run(medium, short)
    check(bad.returncode != 0 and "stationary-seed0 has 1 episodes" in bad.stderr,
          f"a short small run: {bad.stderr}")

print("rl_calibration: OK")
