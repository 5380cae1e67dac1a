#!/usr/bin/env python3
"""Where an rl campaign stands and how long it has left, from its runs' own logs.

    tools/rl_progress.py OUT --plan pretrained:5 baseline:5 random:3 stationary:1 [--json FILE]
                         [--since EARLIER.json [--cores 2]] [--unfinished]

OUT is a `driver rl --out` folder (one ENCODER-seedK sub-folder per run); --plan gives the runs
each encoder (arm) is to make, seeds 0 .. N-1 as `--repeats N` makes them. Per arm it prints the
runs finished, the episode the current run is at, and the hours left on one core: the episodes
left times the arm's mean simulated units per episode (over every episode it has logged) times
its wall-seconds per unit over its last WINDOW episodes (learner included), measured on the
machine that ran them (the last column: when its log was last written). The runs of an arm
go one after the other on one core, so the arm with most hours left sets the campaign's pace.

--since compares with an earlier --json (campaign.sh start writes one): the episodes each run
gained since, and the wall-seconds per simulated unit and core over that time (a session's leg,
for the ledger).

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


def episodes_per_run(out, encoder="*"):
    """An arm's episodes per run, from the config in a manifest of its own runs (arms may differ:
    rl-medium-calibration's stationary makes 20, its random 6), else of any run's (an arm not
    started takes the campaign's)."""
    for pattern in (f"{encoder}-seed*/manifest.json", "*-seed*/manifest.json"):
        for manifest in sorted(out.glob(pattern)):
            return json.loads(manifest.read_text())["config"]["episodes"]
    return None


def arm_progress(out, encoder, runs, per_run, window):
    episodes = []  # every logged episode of the arm, run after run
    per_seed, last_logged = [], None
    for seed in range(runs):
        logged = read_episodes(out / f"{encoder}-seed{seed}")
        episodes += logged
        if logged:  # when its last episode was logged (packs keep the times): the rate's machine
            mtime = (out / f"{encoder}-seed{seed}" / "log.jsonl").stat().st_mtime
            last_logged = max(last_logged or mtime, mtime)
        per_seed.append({"seed": seed, "episodes": len(logged),
                         "units": sum(u for u, _ in logged)})
    finished = sum(per_run is not None and r["episodes"] >= per_run for r in per_seed)
    # The runs begun and not finished (a queue may have several of one arm under way).
    current = [{"seed": r["seed"], "episode": r["episodes"]} for r in per_seed
               if r["episodes"] and (per_run is None or r["episodes"] < per_run)]
    left = None
    if per_run is not None:
        left = runs * per_run - sum(min(r["episodes"], per_run) for r in per_seed)
    arm = {"encoder": encoder, "runs": runs, "finished_runs": finished, "current": current,
           "per_run": per_seed, "episodes_logged": len(episodes), "episodes_left": left,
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


def leg(before, arms, cores):
    """What was made since an earlier --json of the same campaign: per run the episodes and
    simulated units gained, and the wall-seconds per unit and core over the whole interval."""
    then = datetime.datetime.fromisoformat(before["written_utc"])
    now = datetime.datetime.now(datetime.timezone.utc)
    wall = (now - then).total_seconds()
    earlier = {(a["encoder"], r["seed"]): r for a in before["arms"] for r in a.get("per_run", [])}
    lines, units = [], 0.0
    for a in arms:
        for r in a["per_run"]:
            old = earlier.get((a["encoder"], r["seed"]), {"episodes": 0, "units": 0.0})
            if r["episodes"] > old["episodes"]:
                lines.append(f"{a['encoder']}-seed{r['seed']} episodes {old['episodes']} -> "
                             f"{r['episodes']}")
                units += r["units"] - old["units"]
    rate = wall * cores / units if units > 0 else None
    head = (f"since {then:%Y-%m-%d %H:%M} UTC ({wall / 3600:.2f} h): {units:.0f} simulated units"
            + (f", {rate:.1f} wall-s per unit and core on {cores} cores" if rate else ""))
    return head, lines


def parse_plan(items, tool="rl_progress"):
    """--plan's ENCODER:RUNS entries as (encoder, runs) (also tools/rl_queue.py's)."""
    plan = []
    for item in items:
        encoder, _, runs = item.partition(":")
        if not encoder or not runs.isdigit() or int(runs) < 1:
            sys.exit(f"{tool}: --plan entry '{item}': expected ENCODER:RUNS, RUNS >= 1")
        plan.append((encoder, int(runs)))
    return plan


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path, help="the campaign's `driver rl --out` folder")
    parser.add_argument("--plan", nargs="+", required=True, metavar="ENCODER:RUNS")
    parser.add_argument("--window", type=int, default=10,
                        help="episodes over which the wall-seconds per unit are measured")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    parser.add_argument("--since", type=Path, metavar="JSON",
                        help="also say what was made since an earlier --json of this campaign "
                             "(a session's leg)")
    parser.add_argument("--cores", type=int, default=2,
                        help="with --since: the cores the runs had, for the rate per core")
    parser.add_argument("--unfinished", action="store_true",
                        help="print only the arms with a run not finished, one line, space-"
                             "separated (empty when the campaign is finished)")
    args = parser.parse_args()
    if not args.out.is_dir():
        sys.exit(f"rl_progress: {args.out}: no such folder")
    if args.window < 1:
        sys.exit(f"rl_progress: --window {args.window}: must be at least 1")
    per_run = episodes_per_run(args.out)
    arms = [arm_progress(args.out, e, n, episodes_per_run(args.out, e), args.window)
            for e, n in parse_plan(args.plan)]
    if args.unfinished:
        print(" ".join(a["encoder"] for a in arms if a["finished_runs"] < a["runs"]))
        return

    print(f"{'arm':<11} {'runs done':>9}  {'stands':<26} {'episodes left':>13} "
          f"{'units/ep':>8} {'wall-s/unit':>11} {'hours left':>10}  log written (UTC)")
    for a in arms:
        now = "finished" if a["finished_runs"] == a["runs"] else "not started"
        if a["current"]:
            now = "seed " + ", ".join(f"{c['seed']} after ep {c['episode']}" for c in a["current"])
        fmt = lambda value, spec: "?" if value is None else format(value, spec)  # noqa: E731
        print(f"{a['encoder']:<11} {a['finished_runs']:>4} of {a['runs']:<2}  {now:<26} "
              f"{fmt(a['episodes_left'], 'd'):>13} {fmt(a['units_per_episode'], '.1f'):>8} "
              f"{fmt(a['wall_s_per_unit'], '.1f'):>11} {fmt(a['hours_left'], '.1f'):>10}  "
              f"{a['last_logged_utc'] or '-'}")
    known = [a["hours_left"] for a in arms if a["hours_left"] is not None]
    unknown = [a["encoder"] for a in arms if a["hours_left"] is None]
    print(f"core-hours left: {sum(known):.1f}"
          + (f" (and {', '.join(unknown)}: not started, no rate yet)" if unknown else ""))
    if args.since:
        head, lines = leg(json.loads(args.since.read_text()), arms, args.cores)
        print(head)
        for line in lines:
            print(f"  {line}")
    if args.json:
        written = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        args.json.write_text(json.dumps({"written_utc": written, "episodes_per_run": per_run,
                                         "arms": arms}, indent=1))


if __name__ == "__main__":
    main()
