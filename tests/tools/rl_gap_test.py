#!/usr/bin/python3
"""tools/rl_gap.py on fabricated logs whose answers are known by hand: a diagnostic's time-weighted
mean Cd and mean |y'|, the stationary level over the same flow times when the stationary run has
them and over all of it when not, the difference, and a log with a missing episode refused."""
import json
import os
import subprocess
import sys
import tempfile

tool = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_gap.py")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def write_run(folder, encoder, t0, episodes, pos_max=None):
    """episodes: (mean Cd, [(duration, y_target), ...]) per episode, from flow time t0."""
    os.makedirs(folder)
    with open(os.path.join(folder, "manifest.json"), "w") as f:
        json.dump({"config": {} if pos_max is None else {"posMax": pos_max}}, f)
    t = t0
    with open(os.path.join(folder, "log.jsonl"), "w") as f:
        for k, (cd, moves) in enumerate(episodes, start=1):
            actions, start = [], t
            for duration, y in moves:
                actions.append({"t_start": t, "t_end": t + duration, "y_target": y,
                                "reward_parts": {"drag": cd}})
                t += duration
            f.write(json.dumps({"episode": k, "encoder": encoder, "t_start": start, "t_end": t,
                                "mean_cd": cd, "actions": actions}) + "\n")


def run(*args):
    return subprocess.run([sys.executable, tool, *args], capture_output=True, text=True)


with tempfile.TemporaryDirectory() as tmp:
    stationary = os.path.join(tmp, "stationary-seed0")
    # Four 10-unit episodes from t = 150 at 0.5, 0.7, 0.5, 0.6: 0.6 over t 150-170, 0.575 over all.
    write_run(stationary, "stationary", 150.0,
              [(0.5, [(10, 0.0)]), (0.7, [(10, 0.0)]), (0.5, [(10, 0.0)]), (0.6, [(10, 0.0)])])
    jitter = os.path.join(tmp, "jitter-0.03")
    # t 150-170: 5 units at 0.7 (|y'| 0.02 for 5), then 15 at 0.9 (|y'| 0.01 for 10, 0.03 for 5).
    write_run(jitter, "random", 150.0,
              [(0.7, [(5, 0.02)]), (0.9, [(10, -0.01), (5, 0.03)])], pos_max=0.03)
    hold = os.path.join(tmp, "hold-baseline-seed3")
    write_run(hold, "stationary", 1000.0, [(0.62, [(10, 0.0)]), (0.6, [(10, 0.0)])])

    result = run(jitter, hold, "--stationary", stationary, "--json", os.path.join(tmp, "gap.json"))
    check(result.returncode == 0, f"rl_gap failed: {result.stderr}")
    with open(os.path.join(tmp, "gap.json")) as f:
        rows = {r["name"]: r for r in json.load(f)["diagnostics"]}

    j = rows["jitter-0.03"]
    check(abs(j["mean_cd"] - (0.7 * 5 + 0.9 * 15) / 20) < 1e-12, f"jitter mean Cd {j['mean_cd']}")
    check(abs(j["mean_abs_target_y"] - (0.02 * 5 + 0.01 * 10 + 0.03 * 5) / 20) < 1e-12,
          f"jitter |y'| {j['mean_abs_target_y']}")
    check(j["stationary_over"] == "same flow times" and abs(j["stationary_cd"] - 0.6) < 1e-12,
          f"jitter's stationary level {j['stationary_cd']} over {j['stationary_over']}")
    check(abs(j["difference"] - (0.85 - 0.6)) < 1e-12, f"jitter difference {j['difference']}")
    check(j["posMax"] == 0.03 and j["encoder"] == "random", f"jitter row {j}")
    check([e["mean_cd"] for e in j["episodes"]] == [0.7, 0.9], f"jitter episodes {j['episodes']}")

    h = rows["hold-baseline-seed3"]
    check(h["stationary_over"] == "all episodes" and abs(h["stationary_cd"] - 0.575) < 1e-12,
          f"hold's stationary level {h['stationary_cd']} over {h['stationary_over']}")
    check(abs(h["difference"] - (0.61 - 0.575)) < 1e-12, f"hold difference {h['difference']}")
    check("hold-baseline-seed3" in result.stdout and "+0.0350" in result.stdout,
          f"the printed table: {result.stdout}")

    # A log with an episode missing: refused, the file named.
    gappy = os.path.join(tmp, "gappy")
    write_run(gappy, "random", 150.0, [(0.7, [(5, 0.02)]), (0.9, [(5, 0.02)]), (0.8, [(5, 0.0)])])
    path = os.path.join(gappy, "log.jsonl")
    with open(path) as f:
        lines = f.readlines()
    with open(path, "w") as f:
        f.writelines([lines[0], lines[2]])
    bad = run(gappy, "--stationary", stationary)
    check(bad.returncode != 0 and path in bad.stderr and "not all there" in bad.stderr,
          f"a gappy log: {bad.stderr}")

print("rl_gap: OK")
