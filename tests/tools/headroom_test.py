#!/usr/bin/python3
"""tools/headroom.py on fabricated series and runs whose answers are known by hand: each task's
metric per block (mean Cd, the std of Cl within a block across moves, the harvested power Cl vy),
the expansion of a plan's grids into settings and driver configs, the selection on the first
half and the difference on the second, and a task's verdict by its threshold and interval."""
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tools"))
import headroom  # noqa: E402

TOOL = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "headroom.py")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def close(a, b, tol=1e-12):
    return abs(a - b) <= tol


# ---- The metrics on a fabricated series ----------------------------------------------------------
# Samples every 0.5 from t = 0.5 to 4: two blocks of 2 units, (0, 2] and (2, 4].
t = np.arange(1, 9) * 0.5
series = {
    "time": t,
    "agent_cd": np.array([1, 2, 3, 4, 5, 5, 5, 5], float),
    # Block 1: Cl 1, -1, 1, -1 (std 1); block 2: 2, 2, 2, 2 (std 0): the std is within a block, so
    # the jump of the mean between blocks (between moves) is not counted as fluctuation.
    "agent_cl": np.array([1, -1, 1, -1, 2, 2, 2, 2], float),
    # y: 0, 0.5, 1.0, 1.5 (vy = 1 from the second sample on), then back down at vy = -1.
    "agent_y": np.array([0, 0.5, 1, 1.5, 1, 0.5, 0, -0.5], float),
    "obstacle_y": np.zeros(8),
}
cd = headroom.score_blocks(series, "mean_cd", 0, 4, 2)
check(cd == [2.5, 5.0], f"mean Cd per block {cd}")
lift = headroom.score_blocks(series, "lift_std", 0, 4, 2)
check(close(lift[0], 1.0) and close(lift[1], 0.0), f"lift std per block {lift}")
power = headroom.score_blocks(series, "harvest_power", 0, 4, 2)
# Block 1: the first sample has no velocity; then Cl vy = -1, 1, -1 -> mean -1/3. Block 2: vy -1
# everywhere, Cl 2 -> -2 (the flow works against the agent's motion).
check(close(power[0], -1 / 3) and close(power[1], -2.0), f"harvested power per block {power}")
try:
    headroom.score_blocks(series, "mean_cd", 0, 6, 2)
    check(False, "a block without samples must fail")
except ValueError as error:
    check("no samples in block (4, 6]" in str(error), str(error))

# The std of Cl within windows: Cl = sin(2 pi t / 4) sampled every 0.1 from t = 0.1 to 8. In
# windows of 4 units (one period) the std is that of a sine, 1/sqrt(2) (40 samples of a whole
# period: exactly); in windows of 2 units (half periods) each window holds one arch, whose std is
# sqrt(1/2 - 4/pi^2) = 0.31 continuously (here: the sampled arch's); the mean between windows
# does not count. Windows must fit whole before the end.
tt = np.arange(1, 81) * 0.1
wave = {"time": tt, "agent_cl": np.sin(2 * np.pi * tt / 4)}
check(close(headroom.window_lift_std(wave, 0, 8, 4), 1 / math.sqrt(2), 1e-9),
      headroom.window_lift_std(wave, 0, 8, 4))
arch = float(np.sin(2 * np.pi * tt[:20] / 4).std())
check(close(headroom.window_lift_std(wave, 0, 8, 2), arch, 1e-9) and abs(arch - 0.31) < 0.01,
      "half periods")
# Whole periods hold whatever their start: tiled from 4 starts, still 1/sqrt(2).
check(close(headroom.window_lift_std(wave, 0, 8, 4, offsets=4), 1 / math.sqrt(2), 1e-9), "offsets")
one = headroom.window_lift_std(wave, 0, 8, 8)  # a single window, the whole series
check(close(one, float(np.sin(2 * np.pi * tt / 4).std())), one)
try:
    headroom.window_lift_std(wave, 0, 8, 9)
    check(False, "a window longer than the series must fail")
except ValueError as error:
    check("no window of 9 units" in str(error), str(error))

# ---- The plan's grids -----------------------------------------------------------------------
plan = json.load(open(headroom.DEFAULT_PLAN))
settings = headroom.expand(plan)
names = [f"{s['flow']}/{s['name']}" for s in settings]
check("fixed/periodic-A0.5-T6.8" in names and "moving/follower-L8-k1-v0.2" in names, names)
check(len([n for n in names if n.startswith("fixed/periodic")]) == 6, names)
check(len([n for n in names if n.startswith("fixed/phaseLocked")]) == 8, names)
check(sum(s["flow"] == "fixed" and s["encoder"] in ("periodic", "phaseLocked") for s in settings) >= 12,
      "at least 12 slalom settings")
follower = next(s for s in settings if s["name"] == "follower-L8-k1-v0.2")
config = headroom.run_config(plan, follower)
check(config["reference"] == {"lag": 8, "gain": 1, "speedMax": 0.2}, config)
check(config["obstacleMode"] == "random" and config["stopTime"] == plan["to"], config)
check(config["developTime"] == plan["from"], config)
check(not next(s for s in settings if s["encoder"] == "periodic")["informed"], "periodic is blind")
# Each task's driver config (what a learner trains on) has its flow's obstacle.
for task in plan["tasks"]:
    text = open(os.path.join(headroom.ROOT, task["config"])).read()
    task_config = json.loads("\n".join(l.split("//")[0] for l in text.splitlines()))
    for key, value in plan["flows"][task["flow"]].items():
        check(task_config.get(key) == value, f"{task['name']}: {key} {task_config.get(key)} != {value}")
check(follower["informed"], "the follower is informed")

# ---- Selection and verdict on fabricated runs ----------------------------------------------------
# Four blocks of 1 unit from t = 10: selection on blocks 1-2, evaluation on 3-4. "blind-a" is best
# on the selection half but not on the evaluation half; the verdict must use the evaluation half.
mini = {"from": 10, "to": 14, "block": 1,
        "tasks": [{"name": "drag", "flow": "fixed", "metric": "mean_cd", "better": "lower",
                   "threshold": 0.03},
                  {"name": "harvest", "flow": "fixed", "metric": "harvest_power",
                   "better": "higher", "threshold": 0.5}],
        "flows": {"fixed": {"obstacleMode": "fixed"}},
        "settings": [{"flow": "fixed", "encoder": "stationary"},
                     {"flow": "fixed", "encoder": "periodic", "grid": {"amplitude": [0.5]}},
                     {"flow": "fixed", "encoder": "phaseLocked", "grid": {"phase": [0, 1]}}]}
blocks_cd = {"stationary": [0.60, 0.60, 0.62, 0.58],
             "periodic-A0.5": [0.50, 0.50, 0.70, 0.72],
             "phaseLocked-phi0": [0.55, 0.55, 0.50, 0.54],
             "phaseLocked-phi1": [0.70, 0.70, 0.40, 0.40]}
with tempfile.TemporaryDirectory() as runs:
    for name, values in blocks_cd.items():
        folder = os.path.join(runs, "out", "fixed", name)
        os.makedirs(folder)
        times, cds, cls, ys = [], [], [], []
        for k, value in enumerate(values):
            # 10 samples a block at Cd = value; the agent still (no harvest) but for phaseLocked,
            # whose lift is along its motion (Cl = vy = 1): power 1 in every block.
            for j in range(1, 11):
                time = 10 + k + j / 10
                times.append(time), cds.append(value)
                moving = name.startswith("phaseLocked")
                ys.append(time if moving else 0.0), cls.append(1.0 if moving else 0.3)
        with open(os.path.join(folder, "trajectory.jsonl"), "w") as f:
            f.write(json.dumps({"time": times, "agent_y": ys, "agent_cd": cds, "agent_cl": cls,
                                "obstacle_y": [0] * len(times)}) + "\n")
        with open(os.path.join(folder, "log.jsonl"), "w") as f:
            f.write(json.dumps({"t_start": 10, "t_end": 14, "wall_s": 40}) + "\n")
    out = os.path.join(runs, "headroom.json")
    result = headroom.analyse(runs, mini, out, os.path.join(runs, "headroom.png"))
    check(os.path.exists(os.path.join(runs, "headroom.png")), "the figure")
    drag = next(x for x in result["tasks"] if x["name"] == "drag")
    # Selected on blocks 1-2: blind periodic (0.50 < 0.60), informed phaseLocked-phi0 (0.55).
    check(drag["flow_blind"]["setting"] == "periodic-A0.5", drag["flow_blind"])
    check(drag["informed"]["setting"] == "phaseLocked-phi0", drag["informed"])
    # Evaluated on blocks 3-4: 0.71 against 0.52: a gain of 0.19.
    check(close(drag["flow_blind"]["level"], 0.71) and close(drag["informed"]["level"], 0.52),
          drag)
    check(close(drag["difference"], 0.19, 1e-12), drag["difference"])
    # Welch by hand: variances 2e-4 and 8e-4 over 2 blocks each, se = sqrt(1e-4 + 4e-4), dof =
    # (5e-4)^2 / ((1e-4)^2 + (4e-4)^2) = 25/17.
    from scipy import stats
    se = math.sqrt(5e-4)
    half = stats.t.ppf(0.975, 25 / 17) * se
    check(close(drag["ci95"][0], 0.19 - half, 1e-9) and close(drag["ci95"][1], 0.19 + half, 1e-9),
          drag["ci95"])
    check(drag["headroom"] == (0.19 - half > 0), drag)
    harvest = next(x for x in result["tasks"] if x["name"] == "harvest")
    # Blind harvests 0 (held), informed 1 in every block: gain 1 with a zero-width interval.
    check(close(harvest["difference"], 1.0, 1e-9) and harvest["headroom"], harvest)
    check(result["complete"] and json.load(open(out))["tasks"][0]["name"] == "drag", "written")

    # status reads the same folders.
    status = subprocess.run([sys.executable, TOOL, "status", runs, "--plan",
                             os.path.join(runs, "plan.json")], capture_output=True, text=True)
    check(status.returncode != 0, "status without a plan file fails")
    with open(os.path.join(runs, "plan.json"), "w") as f:
        json.dump(mini, f)
    status = subprocess.run([sys.executable, TOOL, "status", runs, "--plan",
                             os.path.join(runs, "plan.json")], capture_output=True, text=True)
    check(status.returncode == 0 and "4 of 4 settings finished" in status.stdout, status.stdout)
print("headroom: ok")
