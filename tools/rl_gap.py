#!/usr/bin/python3
"""Why the learners that learned to hold the centreline still end above the stationary agent
(docs/rl.md, "The gap to stationary"): the table of the diagnostic runs made for it on the real
solver, after the campaign's endpoints were read (descriptive, not a test):

    tools/rl_gap.py DIAGNOSTIC... --stationary RUN [--json FILE]

Each DIAGNOSTIC is a run folder of `driver rl` (log.jsonl, manifest.json), for instance
  - a hold: the stationary arm started where a learner stopped (tools/rl_fork_state.py), which
    shows whether the flow that learner met differs for good or only while the agent moves;
  - a jitter: the random arm with a small posMax from the campaign's developed flow: state-blind
    moves across the centreline of at most posMax D, the size of a learner's exploration noise
    near the end of training (its position output sits at -1, where the move is 0 D, and the
    policy's std of ~0.05 makes about half its moves 0.01-0.06 D long).
RUN is the campaign's stationary run. Per DIAGNOSTIC: each episode's time-weighted mean Cd and
mean |y'|, the same over all its episodes, and the stationary run's mean Cd over the same flow
times (its episodes that lie within the diagnostic's span) or, when it has none there, over all
its episodes (`stationary_over` says which; its level does not drift: rl_campaign.py's
stationary_drift). Standard library only.
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rl_campaign import centreline_distance, endpoint, read_log  # noqa: E402


def read_run(folder):
    log = os.path.join(folder, "log.jsonl")
    if not os.path.isfile(log):
        sys.exit(f"rl_gap: {log}: missing (a run folder of driver rl)")
    lines = sorted(read_log(log), key=lambda l: l["episode"])
    if not lines:
        sys.exit(f"rl_gap: {log}: no episodes")
    manifest = {}
    if os.path.isfile(os.path.join(folder, "manifest.json")):
        with open(os.path.join(folder, "manifest.json")) as f:
            manifest = json.load(f)
    return lines, manifest


def time_weighted(lines):
    """Mean Cd over the episodes, each weighted by its duration (the endpoint's definition)."""
    return endpoint(lines, lines[0]["episode"], lines[-1]["episode"])


def stationary_level(stationary, t_start, t_end):
    within = [l for l in stationary
              if l["t_start"] >= t_start - 1e-9 and l["t_end"] <= t_end + 1e-9]
    if within:
        return time_weighted(within), "same flow times"
    return time_weighted(stationary), "all episodes"


def diagnose(folder, stationary):
    lines, manifest = read_run(folder)
    first, last = lines[0]["episode"], lines[-1]["episode"]
    if [l["episode"] for l in lines] != list(range(first, last + 1)):
        sys.exit(f"rl_gap: {folder}/log.jsonl: episodes {first}..{last} are not all there once")
    config = manifest.get("config", {})
    t_start, t_end = lines[0]["t_start"], lines[-1]["t_end"]
    level, over = stationary_level(stationary, t_start, t_end)
    mean_cd = time_weighted(lines)
    return {
        "name": os.path.basename(os.path.normpath(folder)),
        "encoder": lines[0].get("encoder"),
        "posMax": config.get("posMax"),
        "t_start": t_start,
        "t_end": t_end,
        "episodes": [{"episode": l["episode"], "t_start": l["t_start"], "t_end": l["t_end"],
                      "mean_cd": l["mean_cd"],
                      "mean_abs_target_y": centreline_distance([l], l["episode"], l["episode"])}
                     for l in lines],
        "mean_cd": mean_cd,
        "mean_abs_target_y": centreline_distance(lines, first, last),
        "stationary_cd": level,
        "stationary_over": over,
        "difference": mean_cd - level,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("diagnostics", nargs="+", help="run folders of driver rl")
    parser.add_argument("--stationary", required=True, help="the campaign's stationary run folder")
    parser.add_argument("--json", help="write the table here")
    args = parser.parse_args()
    stationary, _ = read_run(args.stationary)
    rows = [diagnose(d, stationary) for d in args.diagnostics]
    print("| run | encoder | posMax | flow times | mean Cd | mean abs y' (D) | stationary | "
          "difference |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        pos = "" if r["posMax"] is None else f"{r['posMax']:g}"
        print(f"| {r['name']} | {r['encoder']} | {pos} | {r['t_start']:g}-{r['t_end']:g} | "
              f"{r['mean_cd']:.4f} | {r['mean_abs_target_y']:.3f} | {r['stationary_cd']:.4f} "
              f"({r['stationary_over']}) | {r['difference']:+.4f} |")
        print("|  | per episode |  |  | " +
              " ".join(f"{e['mean_cd']:.3f}" for e in r["episodes"]) + " |  |  |  |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"diagnostics": rows, "stationary": os.path.basename(
                os.path.normpath(args.stationary))}, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
