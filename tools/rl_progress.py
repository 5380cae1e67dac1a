#!/usr/bin/env python3
"""Where an rl campaign stands and how long it has left, from its runs' own logs.

    tools/rl_progress.py OUT --plan pretrained:5 baseline:5 random:3 stationary:1 [--json FILE]

OUT is a `driver rl --out` folder (one ENCODER-seedK sub-folder per run); --plan gives the runs
each encoder (arm) is to make, seeds 0 .. N-1 as `--repeats N` makes them. Per arm it prints the
runs finished, the episode the current run is at, and the hours left on one core: the episodes
left times the arm's mean simulated units per episode (over every episode it has logged) times
its wall-seconds per unit over its last WINDOW episodes (learner included), measured on the
machine that ran them (the last column: when its log was last written). The runs of an arm
go one after the other on one core, so the arm with most hours left sets the campaign's pace.

It reads progress only (episodes, flow time, wall time), never a drag number: a partial run's
endpoint is not read (docs/rl.md). `tools/campaign.sh status` calls it for the rl campaigns.
"""
import argparse
import datetime
import json
import statistics
import sys
from pathlib import Path


def read_episodes(run):
    """Per logged episode of RUN/log.jsonl: (simulated units, wall seconds), in episode order."""
    by_episode = {}
    path = run / "log.jsonl"
    if not path.exists():
        return []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
            record = (entry["episode"], entry["t_end"] - entry["t_start"], entry["wall_s"])
        except (ValueError, KeyError, TypeError) as error:
            sys.exit(f"rl_progress: {path}:{number}: not an episode line ({error})")
        # Environments side by side (--envs) log one line each: they share the wall time.
        units, wall = by_episode.get(record[0], ([], []))
        units.append(record[1])
        wall.append(record[2])
        by_episode[record[0]] = (units, wall)
    return [(statistics.mean(u), max(w)) for _, (u, w) in sorted(by_episode.items())]


def episodes_per_run(out):
    """The campaign's episodes per run, from the config in any run's manifest."""
    for manifest in sorted(out.glob("*-seed*/manifest.json")):
        return json.loads(manifest.read_text())["config"]["episodes"]
    return None


def arm_progress(out, encoder, runs, per_run, window):
    episodes = []  # every logged episode of the arm, run after run
    finished, current, last_logged = 0, None, None
    for seed in range(runs):
        logged = read_episodes(out / f"{encoder}-seed{seed}")
        episodes += logged
        if logged:  # when its last episode was logged (packs keep the times): the rate's machine
            last_logged = (out / f"{encoder}-seed{seed}" / "log.jsonl").stat().st_mtime
        if per_run is not None and len(logged) >= per_run:
            finished += 1
        elif logged and current is None:
            current = {"seed": seed, "episode": len(logged)}
    left = None
    if per_run is not None:
        left = runs * per_run - sum(min(len(read_episodes(out / f"{encoder}-seed{s}")), per_run)
                                    for s in range(runs))
    arm = {"encoder": encoder, "runs": runs, "finished_runs": finished, "current": current,
           "episodes_logged": len(episodes), "episodes_left": left,
           "units_per_episode": None, "wall_s_per_unit": None, "hours_left": None,
           "last_logged_utc": None if last_logged is None else datetime.datetime.fromtimestamp(
               last_logged, datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")}
    if episodes:
        recent = episodes[-window:]
        arm["units_per_episode"] = statistics.mean(u for u, _ in episodes)
        arm["wall_s_per_unit"] = sum(w for _, w in recent) / sum(u for u, _ in recent)
        if left is not None:
            arm["hours_left"] = left * arm["units_per_episode"] * arm["wall_s_per_unit"] / 3600
    return arm


def parse_plan(items):
    plan = []
    for item in items:
        encoder, _, runs = item.partition(":")
        if not encoder or not runs.isdigit() or int(runs) < 1:
            sys.exit(f"rl_progress: --plan entry '{item}': expected ENCODER:RUNS, RUNS >= 1")
        plan.append((encoder, int(runs)))
    return plan


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path, help="the campaign's `driver rl --out` folder")
    parser.add_argument("--plan", nargs="+", required=True, metavar="ENCODER:RUNS")
    parser.add_argument("--window", type=int, default=10,
                        help="episodes over which the wall-seconds per unit are measured")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()
    if not args.out.is_dir():
        sys.exit(f"rl_progress: {args.out}: no such folder")
    if args.window < 1:
        sys.exit(f"rl_progress: --window {args.window}: must be at least 1")
    per_run = episodes_per_run(args.out)
    arms = [arm_progress(args.out, e, n, per_run, args.window) for e, n in parse_plan(args.plan)]

    print(f"{'arm':<11} {'runs done':>9}  {'stands':<18} {'episodes left':>13} "
          f"{'units/ep':>8} {'wall-s/unit':>11} {'hours left':>10}  log written (UTC)")
    for a in arms:
        now = "finished" if a["finished_runs"] == a["runs"] else "not started"
        if a["current"]:
            now = f"seed {a['current']['seed']} after ep {a['current']['episode']}"
        fmt = lambda value, spec: "?" if value is None else format(value, spec)  # noqa: E731
        print(f"{a['encoder']:<11} {a['finished_runs']:>4} of {a['runs']:<2}  {now:<18} "
              f"{fmt(a['episodes_left'], 'd'):>13} {fmt(a['units_per_episode'], '.1f'):>8} "
              f"{fmt(a['wall_s_per_unit'], '.1f'):>11} {fmt(a['hours_left'], '.1f'):>10}  "
              f"{a['last_logged_utc'] or '-'}")
    known = [a["hours_left"] for a in arms if a["hours_left"] is not None]
    unknown = [a["encoder"] for a in arms if a["hours_left"] is None]
    print(f"core-hours left: {sum(known):.1f}"
          + (f" (and {', '.join(unknown)}: not started, no rate yet)" if unknown else ""))
    if args.json:
        args.json.write_text(json.dumps({"episodes_per_run": per_run, "arms": arms}, indent=1))


if __name__ == "__main__":
    main()
