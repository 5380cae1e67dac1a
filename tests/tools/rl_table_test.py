#!/usr/bin/python3
"""tools/rl_table.py on a fabricated `driver rl` output folder whose answers are known by hand:
summary.json (as runRl in driver/stages/rl.cpp writes it, lastEpisodes 2) over three runs of
four episodes, and their log.jsonl. baseline-seed1's log has a fifth episode the summary does
not hold yet (the table must leave it out) and stationary-seed0 is not in the summary at all.
The same summary with the keys older binaries wrote (snake_case) gives the same table. Also: no
summary.json, and a log whose learning curve differs from the summary's, both refused."""
import json
import math
import os
import subprocess
import sys
import tempfile

TOOL = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_table.py")
# The moves of every episode k = 1..4 of every run: |y_target| 0.25 on average over episodes
# 1-2 and 0.875 over episodes 3-4.
Y_TARGETS = [[0.1, -0.3], [0.5, 0.1], [0.9, -0.9], [1.0, 0.7]]
CURVES = {"baseline-seed0": [1.0, 0.9, 0.8, 0.7],
          "baseline-seed1": [1.2, 1.0, 0.6, 0.6],
          "random-seed0": [1.0, 1.0, 1.0, 1.0]}


def write_log(out, run, curve, targets):
    """One log.jsonl line per episode: 60 s wall, 6 s of it the learner, 10 units simulated;
    each move's reward is minus the episode's mean Cd."""
    os.makedirs(os.path.join(out, run))
    encoder, seed = run.split("-seed")
    with open(os.path.join(out, run, "log.jsonl"), "w") as f:
        for k, (cd, ys) in enumerate(zip(curve, targets), start=1):
            line = {"episode": k, "encoder": encoder, "seed": int(seed), "mean_cd": cd,
                    "t_start": 10.0 * k, "t_end": 10.0 * k + 10, "wall_s": 60.0,
                    "learner_s": 6.0, "actions": [{"y_target": y} for y in ys],
                    "rewards": [-cd for _ in ys]}
            f.write(json.dumps(line) + "\n")


def summary_run(run, curve, tail):
    return {"dir": run, "seed": int(run.split("-seed")[1]), "episodes": len(curve),
            "meanCd": curve, "firstEpisodeCd": curve[0],
            "lastEpisodesCd": sum(curve[-tail:]) / tail,
            "allEpisodesCd": sum(curve) / len(curve)}


# The keys of summary.json before the naming rule (driver binaries before session 16).
OLD_KEYS = {"meanCd": "mean_cd", "firstEpisodeCd": "first_episode_cd",
            "lastEpisodesCd": "last_episodes_cd", "allEpisodesCd": "all_episodes_cd",
            "lastEpisodesCdMean": "last_episodes_cd_mean",
            "lastEpisodesCdStd": "last_episodes_cd_std", "lastEpisodes": "last_episodes",
            "thisInvocation": "this_invocation", "wallSeconds": "wall_s",
            "learnerSeconds": "learner_s"}


def old_keys(value):
    if isinstance(value, dict):
        return {OLD_KEYS.get(k, k): old_keys(v) for k, v in value.items()}
    if isinstance(value, list):
        return [old_keys(v) for v in value]
    return value


def write_summary(out, tail, old=False):
    encoders = {}
    for run, curve in CURVES.items():
        encoders.setdefault(run.split("-seed")[0], {"runs": []})["runs"].append(
            summary_run(run, curve, tail))
    for e in encoders.values():
        last = [r["lastEpisodesCd"] for r in e["runs"]]
        m = sum(last) / len(last)
        e["lastEpisodesCdMean"] = m
        e["lastEpisodesCdStd"] = (math.sqrt(sum((x - m) ** 2 for x in last) / (len(last) - 1))
                                  if len(last) > 1 else 0.0)  # the driver's spreadOf
        e["lastEpisodes"] = tail
    summary = {"config": {"episodes": 10}, "encoders": encoders,
               "thisInvocation": {"wallSeconds": 720.0, "learnerSeconds": 72.0}}
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(old_keys(summary) if old else summary, f)


def run(*args):
    return subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def near(a, b):
    return a is not None and abs(a - b) < 1e-12


with tempfile.TemporaryDirectory() as tmp:
    out = os.path.join(tmp, "out")
    for run_dir, curve in CURVES.items():
        extra = [0.1] if run_dir == "baseline-seed1" else []  # not in the summary yet
        write_log(out, run_dir, curve + extra, Y_TARGETS + [[0.0, 0.0]])
    write_log(out, "stationary-seed0", [0.5] * 4, Y_TARGETS)  # not in the summary at all
    write_summary(out, tail=2)

    table_json = os.path.join(tmp, "table.json")
    result = run(out, "--json", table_json)
    check(result.returncode == 0, f"exit status {result.returncode}: {result.stderr}")
    check("| baseline-seed0 | 4 | 0.950 | 0.750 | 0.850 | 0.700 | 0.25 | 0.88 | 4 min | "
          "40 units | 10.00% |" in result.stdout, result.stdout)
    check("| baseline-seed1 | 4 | 1.100 | 0.600 |" in result.stdout, result.stdout)
    check("stationary" not in result.stdout, "a run outside the summary is left out")
    check("baseline-seed1/log.jsonl has 5 episodes" in result.stderr
          and "stationary-seed0 is not in summary.json" in result.stderr, result.stderr)
    check("| baseline | 2 | 1.025 +- 0.106 | 0.675 +- 0.106 | 0.850 +- 0.000 |" in result.stdout,
          result.stdout)
    check("| random | 1 | 1.000 | 1.000 | 1.000 |" in result.stdout, result.stdout)

    t = json.load(open(table_json))
    check(t["tail"] == 2, f"tail {t['tail']}")
    baseline = t["encoders"]["baseline"]
    check(baseline["runs"] == ["baseline-seed0", "baseline-seed1"], baseline["runs"])
    check(near(baseline["first"]["mean"], 1.025), baseline["first"])
    check(near(baseline["first"]["std"], 0.075 * math.sqrt(2)), baseline["first"])
    check(near(baseline["last"]["mean"], 0.675), baseline["last"])
    check(near(baseline["last"]["std"], 0.075 * math.sqrt(2)), baseline["last"])
    check(near(baseline["all"]["mean"], 0.85) and near(baseline["all"]["std"], 0.0),
          baseline["all"])
    check(t["encoders"]["random"]["last"]["std"] is None, "no spread of one run")
    seed0 = [r for r in t["runs"] if r["run"] == "baseline-seed0"][0]
    check(near(seed0["first_abs_y_target"], 0.25) and near(seed0["last_abs_y_target"], 0.875),
          seed0)
    check(near(seed0["wall_min"], 4.0) and near(seed0["units"], 40.0)
          and near(seed0["learner_share"], 0.1), seed0)
    # 3 runs x 4 episodes x 2 moves; baseline-seed1's fifth episode is not among them.
    bins = t["moves_by_abs_y_target"]
    check([b["moves"] for b in bins] == [6, 3, 3, 3, 9], bins)
    # |y| 0.8-1.0: episode 3's two moves and episode 4's first of each run.
    check(near(bins[4]["mean_cd"], (0.8 + 0.8 + 0.7 + 0.6 * 3 + 1.0 * 3) / 9), bins[4])

    # A summary of an older binary (snake_case keys) reads the same.
    write_summary(out, tail=2, old=True)
    again = run(out)
    check(again.returncode == 0 and again.stdout == result.stdout, again.stderr)

    # A learning curve that is not the summary's is refused.
    os.remove(os.path.join(out, "random-seed0", "log.jsonl"))
    write_log(os.path.join(tmp, "other"), "random-seed0", [0.9] * 4, Y_TARGETS)
    os.replace(os.path.join(tmp, "other", "random-seed0", "log.jsonl"),
               os.path.join(out, "random-seed0", "log.jsonl"))
    result = run(out)
    check(result.returncode != 0 and "differ from those of" in result.stderr, result.stderr)

    # No summary.json: the tool names the file and the command that writes it.
    os.remove(os.path.join(out, "summary.json"))
    result = run(out)
    check(result.returncode != 0 and "summary.json: no such file" in result.stderr
          and "driver rl --out" in result.stderr, result.stderr)
print("rl_table: all checks passed")
