#!/usr/bin/python3
"""tools/rl_progress.py on fabricated logs whose answers are known by hand: runs finished, the
episode an arm stands at, episodes left, units per episode over all its episodes, wall-seconds
per unit over its last WINDOW episodes only, the hours left, side-by-side environments counted
once, an arm not started, and a damaged log line named by file and line."""
import json
import os
import subprocess
import sys
import tempfile

tool = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "rl_progress.py")


def write_run(out, encoder, seed, episodes, envs=1, episodes_per_run=4):
    """episodes: (units, wall seconds) per episode; each env logs a line of its own."""
    folder = os.path.join(out, f"{encoder}-seed{seed}")
    os.makedirs(folder)
    with open(os.path.join(folder, "manifest.json"), "w") as f:
        json.dump({"config": {"episodes": episodes_per_run}}, f)
    t = 150.0
    with open(os.path.join(folder, "log.jsonl"), "w") as f:
        for k, (units, wall) in enumerate(episodes, start=1):
            for env in range(envs):
                f.write(json.dumps({"episode": k, "env": env, "t_start": t, "t_end": t + units,
                                    "wall_s": wall, "mean_cd": 0.8765}) + "\n")
            t += units


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def progress(out, *plan, window=2):
    result = subprocess.run([sys.executable, tool, out, "--plan", *plan, "--window", str(window),
                             "--json", os.path.join(out, "progress.json")],
                            capture_output=True, text=True)
    check(result.returncode == 0, f"rl_progress failed: {result.stderr}")
    with open(os.path.join(out, "progress.json")) as f:
        return {a["encoder"]: a for a in json.load(f)["arms"]}, result.stdout


with tempfile.TemporaryDirectory() as out:
    # pretrained: seed 0 finished (4 episodes of 10 units), seed 1 after 1 of 4; 3 runs planned.
    # Its last two episodes: 10 units in 100 s, then 30 units in 150 s -> 250 / 40 = 6.25 s/unit.
    write_run(out, "pretrained", 0, [(10, 900), (10, 900), (10, 900), (10, 100)])
    write_run(out, "pretrained", 1, [(30, 150)])
    # baseline: two environments side by side log the same episode twice: counted once.
    write_run(out, "baseline", 0, [(20, 40), (20, 40)], envs=2)
    arms, text = progress(out, "pretrained:3", "baseline:1", "random:2")

    p = arms["pretrained"]
    check(p["finished_runs"] == 1, f"pretrained finished runs {p['finished_runs']}")
    check(p["current"] == [{"seed": 1, "episode": 1}], f"pretrained stands at {p['current']}")
    check(p["episodes_left"] == 3 + 4, f"pretrained episodes left {p['episodes_left']}")
    check(abs(p["units_per_episode"] - 70 / 5) < 1e-12, f"units/episode {p['units_per_episode']}")
    check(abs(p["wall_s_per_unit"] - 250 / 40) < 1e-12, f"wall-s/unit {p['wall_s_per_unit']}")
    check(abs(p["hours_left"] - 7 * 14 * 6.25 / 3600) < 1e-12, f"hours left {p['hours_left']}")

    b = arms["baseline"]
    check(b["episodes_logged"] == 2 and b["episodes_left"] == 2, f"baseline {b}")
    check(abs(b["wall_s_per_unit"] - 2.0) < 1e-12, f"baseline wall-s/unit {b['wall_s_per_unit']}")

    r = arms["random"]
    check(r["current"] == [] and r["finished_runs"] == 0 and r["episodes_left"] == 8,
          f"random (not started) {r}")
    check(r["hours_left"] is None, "an arm with no episode has no rate, so no hours left")
    check("random: not started" in text, f"the text does not say random has not started:\n{text}")
    check("mean_cd" not in json.dumps(arms) and "0.87" not in text,
          "progress must not report drag (a partial run's endpoint is not read)")

    # A leg: since the --json above, pretrained seed 1 gains two episodes (50 units) and random
    # seed 0 begins (one of 20 units): 70 units. Two runs of one arm under way are both shown.
    import shutil
    shutil.rmtree(os.path.join(out, "pretrained-seed1"))
    write_run(out, "pretrained", 1, [(30, 150), (25, 100), (25, 100)])
    write_run(out, "pretrained", 2, [(10, 50)])
    write_run(out, "random", 0, [(20, 100)])
    result = subprocess.run([sys.executable, tool, out, "--plan", "pretrained:3", "baseline:1",
                             "random:2", "--since", os.path.join(out, "progress.json")],
                            capture_output=True, text=True)
    check(result.returncode == 0, f"--since failed: {result.stderr}")
    check("80 simulated units" in result.stdout and
          "pretrained-seed1 episodes 1 -> 3" in result.stdout and
          "pretrained-seed2 episodes 0 -> 1" in result.stdout and
          "random-seed0 episodes 0 -> 1" in result.stdout and
          "baseline-seed0" not in result.stdout.split("since")[1] and
          "seed 1 after ep 3, 2 after ep 1" in result.stdout, f"the leg:\n{result.stdout}")

    # --unfinished: only the arms with a run left (pretrained 3 runs of 4 episodes, 2 begun).
    result = subprocess.run([sys.executable, tool, out, "--plan", "pretrained:3", "baseline:1",
                             "--unfinished"], capture_output=True, text=True)
    check(result.stdout == "pretrained baseline\n", f"--unfinished: {result.stdout!r}")

    # Arms of different lengths (rl-medium-calibration: stationary 20 episodes, random 6): each
    # is measured against its own runs' manifests, not against the first manifest found.
    with tempfile.TemporaryDirectory() as mixed:
        write_run(mixed, "random", 0, [(30, 90)] * 2, episodes_per_run=6)
        write_run(mixed, "stationary", 0, [(10, 30)] * 7, episodes_per_run=20)
        arms, _ = progress(mixed, "stationary:1", "random:1", "baseline:1")
        check(arms["stationary"]["finished_runs"] == 0 and
              arms["stationary"]["episodes_left"] == 13, f"stationary of 20 {arms['stationary']}")
        check(arms["random"]["episodes_left"] == 4, f"random of 6 {arms['random']}")
        check(arms["baseline"]["episodes_left"] == 6, f"an arm not begun {arms['baseline']}")

    # A damaged line: the error names the file and the line.
    with open(os.path.join(out, "baseline-seed0", "log.jsonl"), "a") as f:
        f.write('{"episode": 3}\n')
    result = subprocess.run([sys.executable, tool, out, "--plan", "baseline:1"],
                            capture_output=True, text=True)
    check(result.returncode != 0 and "baseline-seed0/log.jsonl:5" in result.stderr,
          f"a damaged line: {result.returncode} {result.stderr}")
    # A malformed plan entry is refused with what is expected.
    result = subprocess.run([sys.executable, tool, out, "--plan", "baseline"],
                            capture_output=True, text=True)
    check(result.returncode != 0 and "ENCODER:RUNS" in result.stderr, f"plan: {result.stderr}")
print("rl_progress: OK")
