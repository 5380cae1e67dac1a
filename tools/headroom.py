#!/usr/bin/python3
"""The headroom sweep: what each task offers a policy that ignores the flow and one that knows it.

    tools/headroom.py run RUNS --driver BIN [--workers 2] [--plan tools/plans/headroom.json]
    tools/headroom.py status RUNS
    tools/headroom.py analyse RUNS --json data/tasks/headroom.json --figure FIG.png
    tools/headroom.py held-lift RUNS --learners DIR [--references DIR] --first 41 --last 50 --json OUT

`run` expands the plan's settings (a reference policy and a grid of its `reference` fields) into
one `driver rl` run each, RUNS/out/<flow>/<setting>/ over the flow's developed state
(RUNS/out/<flow>/developed, made by the first run of the flow that needs it), every run of a flow
over the same flow times: from the developed state (`from`) to the first decision that reaches
`to` (the driver's stopTime). WORKERS runs at a time; a run goes on from its checkpoint
(--resume), a finished one is passed over. A run of a flow whose developed state is still being
made waits for it, so a free core takes a run of another flow first when there is one.

`analyse` scores every run by one function per task (score_blocks), over blocks of `block` units
from `from` to `to`: mean Cd (drag tasks); the std of Cl within each block, across moves
(lift_fluctuation; the block is the fixed window, at least one shedding period); the mean of
Cl vy (harvest: the power the flow does on the agent through its lateral motion). For each task
the best flow-blind setting (stationary, static, periodic) and the best informed one
(phaseLocked, follower) are selected on the first half of the blocks; their levels, difference
and its 95% interval (Welch, over the second half's blocks, treated as independent samples) are
computed on the second half only, so that the selection of many settings does not inflate the
difference. A task has headroom when the informed policy is better by the task's threshold
(absolute, or relative to the flow-blind level) and the interval excludes 0: the rule of
docs/rl.md, written before the sweep ran.

`held-lift` re-scores the held agent (the sweep's fixed/stationary run) for the lift campaign's
metric, the std of Cl within each move: the campaign's stationary reference made 1-unit moves,
the learners' moves lasted several units. For each learner run in the DIRs (log.jsonl of `driver
rl`; of --references DIR only its random and stationary runs) it takes the run's time-weighted
mean move duration over episodes FIRST-LAST and scores the
held agent by the std of Cl within consecutive windows of that length (window_lift_std): the held
level a learner's endpoint is to be compared with.
"""
import argparse
import json
import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PLAN = ROOT / "tools" / "plans" / "headroom.json"
SHORT = {"y": "y", "amplitude": "A", "period": "T", "phase": "phi", "lag": "L", "gain": "k",
         "speedMax": "v"}
INFORMED = {"phaseLocked", "follower", "perceptionFollower"}


def say(text):
    print(f"headroom: {text}", flush=True)


# ---- The plan ----------------------------------------------------------------------------------

def expand(plan):
    """Every setting of the plan: dicts of name, flow, encoder, informed, reference."""
    settings = []
    for entry in plan["settings"]:
        grids = [{}]
        for field, values in entry.get("grid", {}).items():
            grids = [dict(g, **{field: v}) for g in grids for v in values]
        for reference in grids:
            name = "-".join([entry["encoder"]] + [f"{SHORT.get(k, k)}{v:g}" for k, v in reference.items()])
            settings.append({"name": name, "flow": entry["flow"], "encoder": entry["encoder"],
                             "informed": entry["encoder"] in INFORMED, "reference": reference})
    names = [s["flow"] + "/" + s["name"] for s in settings]
    if len(set(names)) != len(names):
        raise SystemExit("headroom: the plan names a setting twice")
    return settings


def run_config(plan, setting):
    """The driver's config of one setting: the flow's obstacle, the stop time, the reference."""
    config = dict(plan["flows"][setting["flow"]])
    # Two decisions an episode: a checkpoint every few units, so a stop loses little.
    config.update({"stopTime": plan["to"], "episodes": 100000, "actionsPerEpisode": 2,
                   "developTime": plan["from"], "snapshotEpisodes": [100000],
                   "reference": setting["reference"]})
    return config


# ---- Reading runs -------------------------------------------------------------------------------

def read_lines(path):
    if not path.exists():
        return []
    lines = []
    for text in path.read_text().splitlines():
        if text.strip():
            try:
                lines.append(json.loads(text))
            except json.JSONDecodeError:
                break  # a line being written
    return lines


def run_dir(runs, setting):
    return Path(runs) / "out" / setting["flow"] / setting["name"]


def reached(runs, setting):
    """The simulated time a run has reached (its log's last episode end), None before any."""
    log = read_lines(run_dir(runs, setting) / "log.jsonl")
    return log[-1]["t_end"] if log else None


def finished(runs, plan, setting):
    t = reached(runs, setting)
    return t is not None and t >= plan["to"] - 1e-9


def samples(runs, setting):
    """The run's samples in time order: dict of numpy arrays time, y, cd, cl, obstacle_y."""
    import numpy as np
    columns = {"time": [], "agent_y": [], "agent_cd": [], "agent_cl": [], "obstacle_y": []}
    for line in read_lines(run_dir(runs, setting) / "trajectory.jsonl"):
        for key in columns:
            columns[key].extend(line.get(key, []))
    out = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
    order = np.argsort(out["time"], kind="stable")
    return {k: v[order] for k, v in out.items()}


# ---- Scoring: one function for every policy of a task -------------------------------------------

def score_blocks(series, metric, start, end, block):
    """The task metric in each block [start + k block, start + (k + 1) block) of `series`.

    mean_cd: the mean Cd of the block's samples; lift_std: the (population) std of Cl within the
    block; harvest_power: the mean of Cl vy, vy the agent's velocity between a sample and the one
    before it (the first sample of the series has none and is left out)."""
    import numpy as np
    t, y = series["time"], series["agent_y"]
    vy = np.full_like(t, np.nan)
    vy[1:] = np.diff(y) / np.diff(t)
    blocks = []
    count = int(round((end - start) / block))
    for k in range(count):
        lo, hi = start + k * block, start + (k + 1) * block
        inside = (t > lo + 1e-9) & (t <= hi + 1e-9)
        if not inside.any():
            raise ValueError(f"no samples in block ({lo:g}, {hi:g}]")
        if metric == "mean_cd":
            blocks.append(float(series["agent_cd"][inside].mean()))
        elif metric == "lift_std":
            blocks.append(float(series["agent_cl"][inside].std()))
        elif metric == "harvest_power":
            power = series["agent_cl"][inside] * vy[inside]
            blocks.append(float(np.nanmean(power)))
        else:
            raise ValueError(f"unknown metric {metric!r}")
    return blocks


def window_lift_std(series, start, end, length, offsets=1):
    """The mean over consecutive windows of `length` units (as many whole ones as fit between
    `start` and `end`) of the (population) std of Cl within each window. With offsets > 1 the
    tiling is repeated from `offsets` starts spread over one window length and every window
    counts: windows near a multiple of half the shedding period would otherwise all sit at the
    same phase, and the level would depend on where the tiling began."""
    import numpy as np
    t, cl = series["time"], series["agent_cl"]
    stds = []
    for k in range(offsets):
        lo = start + k * length / offsets
        while lo + length <= end + 1e-9:
            inside = (t > lo + 1e-9) & (t <= lo + length + 1e-9)
            if inside.sum() >= 2:
                stds.append(float(cl[inside].std()))
            lo += length
    if not stds:
        raise ValueError(f"no window of {length:g} units in ({start:g}, {end:g}]")
    return float(np.mean(stds))


def held_lift(runs, plan, learner_dirs, first, last, json_path, reference_dir=None):
    held = next(s for s in expand(plan) if s["flow"] == "fixed" and s["encoder"] == "stationary")
    if not finished(runs, plan, held):
        raise SystemExit(f"headroom: {run_dir(runs, held)} is not finished")
    series = samples(runs, held)
    rows = []
    logs = [log for folder in learner_dirs for log in sorted(Path(folder).glob("*/log.jsonl"))]
    if reference_dir:
        logs += [log for log in sorted(Path(reference_dir).glob("*/log.jsonl"))
                 if log.parent.name.startswith(("random-", "stationary-"))]
    for log in logs:
        lines = [l for l in read_lines(log) if first <= l["episode"] <= last]
        moves = [a for l in lines for a in l["actions"]]
        if not moves:
            continue
        durations = [a["t_end"] - a["t_start"] for a in moves]
        duration = sum(d * d for d in durations) / sum(durations)  # time-weighted
        endpoint = sum(a["reward_parts"]["lift_std"] * d for a, d in zip(moves, durations)) / sum(
            durations)
        level = window_lift_std(series, plan["from"], plan["to"], duration, offsets=20)
        rows.append({"run": log.parent.name, "source": str(log.parent.parent), "episodes": [first, last],
                     "mean_move_duration": duration, "endpoint_lift_std": endpoint,
                     "held_lift_std_same_windows": level, "ratio_to_held": endpoint / level})
    windows = {f"{w:g}": window_lift_std(series, plan["from"], plan["to"], w, offsets=20)
               for w in (1, 2, 3.4, 4.5, 6.8, 10)}
    out = {"about": "tools/headroom.py held-lift: the held agent (headroom fixed/stationary, "
                    f"t = {plan['from']}-{plan['to']}) scored by the std of Cl within windows as "
                    "long as each learner's moves", "held_run": str(run_dir(runs, held)),
           "held_by_window_length": windows, "runs": rows}
    Path(json_path).parent.mkdir(parents=True, exist_ok=True)
    Path(json_path).write_text(json.dumps(out, indent=1) + "\n")
    for w, v in windows.items():
        print(f"held agent, windows of {w} units: lift std {v:.3f}")
    for r in rows:
        print(f"{r['run']}: moves {r['mean_move_duration']:.2f} units, endpoint "
              f"{r['endpoint_lift_std']:.3f}, held {r['held_lift_std_same_windows']:.3f}, "
              f"ratio {r['ratio_to_held']:.2f}")
    return out


def welch_difference(better, worse, lower_is_better):
    """The informed-minus-blind improvement (positive: `better` is better) and its 95% interval."""
    import numpy as np
    from scipy import stats
    a, b = np.asarray(better), np.asarray(worse)
    gain = (b.mean() - a.mean()) if lower_is_better else (a.mean() - b.mean())
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = math.sqrt(va + vb)
    if se == 0:
        return gain, [gain, gain]
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = stats.t.ppf(0.975, dof) * se
    return float(gain), [float(gain - half), float(gain + half)]


def analyse_task(task, scored, plan):
    """scored: {setting name: (setting, blocks)} of the task's flow. The task's headroom entry."""
    import numpy as np
    lower = task["better"] == "lower"
    half = len(next(iter(scored.values()))[1]) // 2

    def level(blocks, part):
        chosen = blocks[:half] if part == "selection" else blocks[half:]
        return float(np.mean(chosen))

    def best(informed):
        candidates = [(name, s, b) for name, (s, b) in scored.items() if s["informed"] == informed]
        if not candidates:
            return None
        key = (lambda c: level(c[2], "selection")) if lower else (lambda c: -level(c[2], "selection"))
        return min(candidates, key=key)

    entry = {"name": task["name"], "flow": task["flow"], "metric": task["metric"],
             "better": task["better"], "about": task.get("about", ""),
             "settings": {name: {"encoder": s["encoder"], "informed": s["informed"],
                                 "reference": s["reference"],
                                 "selection_level": level(b, "selection"),
                                 "evaluation_level": level(b, "evaluation"),
                                 "blocks": b}
                          for name, (s, b) in scored.items()}}
    blind, informed = best(False), best(True)
    if blind is None or informed is None:
        entry["complete"] = False
        return entry
    gain, ci = welch_difference(informed[2][half:], blind[2][half:], lower)
    blind_level = level(blind[2], "evaluation")
    threshold = task.get("threshold")
    if threshold is None:
        threshold = task["relative_threshold"] * abs(blind_level)
    entry.update({"flow_blind": {"setting": blind[0], "level": blind_level},
                  "informed": {"setting": informed[0], "level": level(informed[2], "evaluation")},
                  "difference": gain, "ci95": ci, "threshold": threshold,
                  "headroom": bool(gain >= threshold and ci[0] > 0), "complete": True})
    return entry


def analyse(runs, plan, json_path, figure):
    settings = expand(plan)
    done = [s for s in settings if finished(runs, plan, s)]
    missing = [f"{s['flow']}/{s['name']}" for s in settings if s not in done]
    series = {(s["flow"], s["name"]): samples(runs, s) for s in done}  # read once, every task
    tasks = []
    for task in plan["tasks"]:
        scored = {}
        for s in done:
            if s["flow"] == task["flow"]:
                scored[s["name"]] = (s, score_blocks(series[(s["flow"], s["name"])], task["metric"],
                                                     plan["from"], plan["to"],
                                                     task.get("window", plan["block"])))
        if scored:
            tasks.append(analyse_task(task, scored, plan))
    out = {"about": "tools/headroom.py analyse: the protocol in docs/rl.md 'Headroom'",
           "from": plan["from"], "to": plan["to"], "block": plan["block"],
           "selection": f"first half of the blocks ({plan['from']}-{(plan['from'] + plan['to']) / 2:g})",
           "evaluation": f"second half ({(plan['from'] + plan['to']) / 2:g}-{plan['to']})",
           "complete": not missing, "missing": missing, "tasks": tasks}
    Path(json_path).parent.mkdir(parents=True, exist_ok=True)
    Path(json_path).write_text(json.dumps(out, indent=1) + "\n")
    say(f"wrote {json_path} ({len(tasks)} tasks; {len(missing)} settings unfinished)")
    if figure:
        plot(out, figure)
    return out


def plot(result, figure):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tasks = result["tasks"]
    fig, axes = plt.subplots(len(tasks), 1, figsize=(10, 2.8 * len(tasks)), squeeze=False)
    for ax, task in zip(axes[:, 0], tasks):
        names = sorted(task["settings"], key=lambda n: (task["settings"][n]["informed"], n))
        levels = [task["settings"][n]["evaluation_level"] for n in names]
        colours = ["tab:orange" if task["settings"][n]["informed"] else "tab:blue" for n in names]
        ax.bar(range(len(names)), levels, color=colours)
        for key, mark in (("flow_blind", "v"), ("informed", "^")):
            if key in task:
                k = names.index(task[key]["setting"])
                ax.plot(k, task[key]["level"], mark, color="black")
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=60, ha="right", fontsize=7)
        verdict = ""
        if task.get("complete"):
            verdict = (f": difference {task['difference']:.3g} [{task['ci95'][0]:.3g}, "
                       f"{task['ci95'][1]:.3g}], headroom {'yes' if task['headroom'] else 'no'}")
        ax.set_title(f"{task['name']} ({task['metric']}, {task['better']} is better){verdict}",
                     fontsize=9)
        lo, hi = min(levels), max(levels)
        ax.set_ylim(lo - 0.1 * (hi - lo + 1e-9), hi + 0.1 * (hi - lo + 1e-9))
    fig.suptitle(f"Headroom: levels over t = {(result['from'] + result['to']) / 2:g}-{result['to']}"
                 " (blue: flow-blind, orange: informed; markers: the settings selected on the first half)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(figure, dpi=110)
    say(f"wrote {figure}")


# ---- Running ------------------------------------------------------------------------------------

def developed(runs, flow):
    return (Path(runs) / "out" / flow / "developed" / "developed.json").exists()


def command(runs, plan, setting, driver):
    config_dir = Path(runs) / "configs" / setting["flow"]
    config_dir.mkdir(parents=True, exist_ok=True)
    config = config_dir / f"{setting['name']}.json"
    config.write_text(json.dumps(run_config(plan, setting), indent=1) + "\n")
    return [str(driver), "rl", "--preset", plan["preset"], "--config", str(config), "--encoder",
            setting["encoder"], "--run-name", setting["name"], "--out",
            str(Path(runs) / "out" / setting["flow"]), "--seed", "0", "--resume", "--no-plot"]


def run(runs, plan, driver, workers):
    settings = expand(plan)
    pending = [s for s in settings if not finished(runs, plan, s)]
    say(f"{len(settings) - len(pending)} of {len(settings)} settings finished; {len(pending)} to run "
        f"on {workers} cores")
    running = {}  # pid -> (setting, process)
    stopping = threading.Event()

    def stop(signum, frame):
        stopping.set()
        for _, process in running.values():
            process.terminate()
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    failed = []
    while (pending or running) and not stopping.is_set():
        while pending and len(running) < workers and not stopping.is_set():
            busy = {s["flow"] for s, _ in running.values()}
            # A flow still being developed by a running run: take another flow's run first.
            ready = [s for s in pending if developed(runs, s["flow"]) or s["flow"] not in busy]
            if not ready:
                break
            setting = ready[0]
            pending.remove(setting)
            process = subprocess.Popen(command(runs, plan, setting, driver))
            running[process.pid] = (setting, process)
            say(f"started {setting['flow']}/{setting['name']} (pid {process.pid})")
        time.sleep(2)
        for pid, (setting, process) in list(running.items()):
            if process.poll() is not None:
                del running[pid]
                if process.returncode == 0 and finished(runs, plan, setting):
                    say(f"finished {setting['flow']}/{setting['name']}")
                elif not stopping.is_set():
                    failed.append(setting)
                    say(f"{setting['flow']}/{setting['name']} failed (status {process.returncode}); "
                        "not taken again until the next start")
    for _, process in running.values():
        process.wait()
    if failed:
        sys.exit(1)


def status(runs, plan):
    settings = expand(plan)
    done = 0
    units_left = 0.0
    rates = []
    for s in settings:
        log = read_lines(run_dir(runs, s) / "log.jsonl")
        t = log[-1]["t_end"] if log else None
        if t is not None and t >= plan["to"] - 1e-9:
            done += 1
            state = "finished"
        else:
            state = "pending" if t is None else f"at t = {t:g}"
            units_left += plan["to"] - (t if t is not None else plan["from"])
        if log:
            wall = sum(line["wall_s"] for line in log)
            units = log[-1]["t_end"] - log[0]["t_start"]
            if units > 0:
                rates.append(wall / units)
        print(f"  {s['flow']}/{s['name']}: {state}")
    rate = sum(rates) / len(rates) if rates else None
    eta = f", ~{units_left * rate / 3600:.1f} core-hours at {rate:.1f} wall-s per unit" if rate else ""
    print(f"headroom: {done} of {len(settings)} settings finished; {units_left:g} units left{eta}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=["run", "status", "analyse", "held-lift"])
    parser.add_argument("runs", help="the sweep's folder (runs/headroom)")
    parser.add_argument("--plan", default=str(DEFAULT_PLAN))
    parser.add_argument("--driver", help="run: the frozen driver")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="analyse: where the headroom table goes")
    parser.add_argument("--figure", help="analyse: the figure (PNG)")
    parser.add_argument("--learners", nargs="+", help="held-lift: folders of driver rl runs")
    parser.add_argument("--references", help="held-lift: a folder whose random and stationary runs count too")
    parser.add_argument("--first", type=int, default=41, help="held-lift: first episode")
    parser.add_argument("--last", type=int, default=50, help="held-lift: last episode")
    args = parser.parse_args()
    plan = json.loads(Path(args.plan).read_text())
    if args.action == "run":
        if not args.driver:
            parser.error("run needs --driver BIN")
        run(args.runs, plan, args.driver, args.workers)
    elif args.action == "status":
        status(args.runs, plan)
    elif args.action == "held-lift":
        if not args.learners or not args.json:
            parser.error("held-lift needs --learners DIR ... and --json FILE")
        held_lift(args.runs, plan, args.learners, args.first, args.last, args.json, args.references)
    else:
        if not args.json:
            parser.error("analyse needs --json FILE")
        analyse(args.runs, plan, args.json, args.figure)


if __name__ == "__main__":
    main()
