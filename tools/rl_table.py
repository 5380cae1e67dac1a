#!/usr/bin/python3
"""The table of an RL output folder (`driver rl --out OUT`), from OUT/summary.json and each run's
log.jsonl:

    tools/rl_table.py OUT [--json FILE]

One Markdown row per run of summary.json, then one per encoder over its seeds: episodes done;
mean agent Cd over the first K, the last K and all episodes, K being the summary's
`lastEpisodes` (a fifth of the episodes of the invocation that wrote it); the lowest episode;
the mean |y_target| of the first and the last K episodes' moves (how far the agent strays from
the centreline, into the obstacle's shielding wake or out of it); wall time, simulated units
and the learner's share of the wall time (sum of learner_s over sum of wall_s). The encoder rows
give mean +- sample std over runs (random motion: the mean of all its episodes is the reference).
Last, every move of every run binned by |y_target|: the drag landscape the agents learn on.

Where each number comes from: the driver already computes per run the learning curve
(`meanCd`), the last-K and all-episode means, and per encoder the mean and std of the last-K
means; they are read from summary.json, not computed again. What it does not hold (the first-K
mean and the lowest episode, taken from its learning curve; the moves, wall and learner times,
read from log.jsonl) is computed here. Standard library only.
"""
import argparse
import json
import math
import os
import sys


def mean(v):
    return sum(v) / len(v) if v else float("nan")


def spread(v):
    if len(v) < 2:
        return float("nan")
    m = mean(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def finite_or_none(x):
    """JSON has no NaN: a spread of one run is written as null."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [finite_or_none(v) for v in x]
    return x


# summary.json's keys before they followed the naming rule of docs/formats.md (camelCase): the
# files of runs made by older binaries (the reduced runs, a campaign's frozen binaries) read the same.
OLD_SUMMARY_KEYS = {"mean_cd": "meanCd", "first_episode_cd": "firstEpisodeCd",
                    "last_episodes_cd": "lastEpisodesCd", "all_episodes_cd": "allEpisodesCd",
                    "last_episodes_cd_mean": "lastEpisodesCdMean",
                    "last_episodes_cd_std": "lastEpisodesCdStd", "last_episodes": "lastEpisodes",
                    "this_invocation": "thisInvocation", "wall_s": "wallSeconds",
                    "learner_s": "learnerSeconds", "learner_share": "learnerShare"}


def current_keys(value):
    """A summary (or part of one) with its old keys renamed; the config's are left alone."""
    if isinstance(value, dict):
        return {OLD_SUMMARY_KEYS.get(k, k): (v if k == "config" else current_keys(v))
                for k, v in value.items()}
    if isinstance(value, list):
        return [current_keys(v) for v in value]
    return value


def read_summary(out):
    path = os.path.join(out, "summary.json")
    if not os.path.isfile(path):
        sys.exit(f"{path}: no such file (`driver rl --out {out}` writes it when its runs end)")
    with open(path) as f:
        return current_keys(json.load(f))


def read_log(out, run):
    """The log.jsonl lines of the episodes summary.json holds of `run`. A log that has more
    (a run resumed after the summary was written) is cut to those, so that every number of a
    row is about the same episodes; a log that disagrees with the summary is an error."""
    path = os.path.join(out, run["dir"], "log.jsonl")
    if not os.path.isfile(path):
        sys.exit(f"{path}: no such file, but {out}/summary.json lists the run")
    with open(path) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    if len(lines) > run["episodes"]:
        print(f"rl_table: {path} has {len(lines)} episodes, summary.json {run['episodes']}: "
              f"the table shows the first {run['episodes']}", file=sys.stderr)
        lines = lines[:run["episodes"]]
    if [line["mean_cd"] for line in lines] != run["meanCd"]:
        sys.exit(f"{path}: its mean_cd differ from those of {out}/summary.json "
                 f"(is the summary of another invocation?)")
    return lines


def run_row(encoder, run, lines, tail):
    """One run's row: the summary's numbers, those computed from its learning curve and from its
    log."""
    cd = run["meanCd"]
    k = min(tail, len(cd))  # as the driver does for a run shorter than the tail

    def stray(episodes):
        return mean([abs(a["y_target"]) for line in episodes for a in line["actions"]])

    wall = sum(line["wall_s"] for line in lines)
    learner = sum(line.get("learner_s", 0.0) for line in lines)
    return {
        "run": run["dir"],
        "encoder": encoder,
        "seed": run["seed"],
        "episodes": run["episodes"],
        "first": mean(cd[:k]),
        "last": run["lastEpisodesCd"],
        "all": run["allEpisodesCd"],
        "min": min(cd),
        "first_abs_y_target": stray(lines[:k]),
        "last_abs_y_target": stray(lines[-k:]),
        "wall_min": wall / 60,
        "units": lines[-1]["t_end"] - lines[0]["t_start"],
        "learner_share": learner / wall if wall > 0 else 0.0,
    }


def encoder_row(summary_of_encoder, rows):
    """{first, last, all: (mean, std) over the encoder's runs}. The last-K pair is the driver's;
    its std of a single run is 0 there, shown here as no spread, like the other two."""
    last_std = summary_of_encoder["lastEpisodesCdStd"] if len(rows) > 1 else float("nan")
    return {
        "first": (mean([r["first"] for r in rows]), spread([r["first"] for r in rows])),
        "last": (summary_of_encoder["lastEpisodesCdMean"], last_std),
        "all": (mean([r["all"] for r in rows]), spread([r["all"] for r in rows])),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out")
    p.add_argument("--json")
    a = p.parse_args()
    if not os.path.isdir(a.out):
        sys.exit(f"{a.out}: not a folder (give the --out folder of driver rl)")
    summary = read_summary(a.out)
    encoders = summary["encoders"]
    if not encoders:
        sys.exit(f"{a.out}/summary.json: no runs")
    tails = {e["lastEpisodes"] for e in encoders.values()}
    if len(tails) != 1:
        sys.exit(f"{a.out}/summary.json: encoders with different lastEpisodes {sorted(tails)}")
    tail = tails.pop()
    listed = {run["dir"] for e in encoders.values() for run in e["runs"]}
    for d in sorted(os.listdir(a.out)):
        if d not in listed and os.path.exists(os.path.join(a.out, d, "log.jsonl")):
            print(f"rl_table: {a.out}/{d} is not in summary.json: left out", file=sys.stderr)

    runs, logs = [], []  # the rows in run-folder order, and each row's log lines
    for encoder, run in sorted(((e, r) for e, s in encoders.items() for r in s["runs"]),
                               key=lambda er: er[1]["dir"]):
        lines = read_log(a.out, run)
        runs.append(run_row(encoder, run, lines, tail))
        logs.append(lines)
    print(f"| run | episodes | Cd first {tail} | Cd last {tail} | Cd all | Cd min "
          f"| abs y' first {tail} | abs y' last {tail} | wall | simulated | learner share |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['run']} | {r['episodes']} | {r['first']:.3f} | {r['last']:.3f} | "
              f"{r['all']:.3f} | {r['min']:.3f} | {r['first_abs_y_target']:.2f} | "
              f"{r['last_abs_y_target']:.2f} | "
              f"{r['wall_min']:.0f} min | {r['units']:.0f} units | "
              f"{100 * r['learner_share']:.2f}% |")
    print()
    print(f"| encoder | runs | Cd first {tail} | Cd last {tail} | Cd all |")
    print("|---|---|---|---|---|")
    by_encoder = {}
    for encoder in sorted(encoders):
        rows = [r for r in runs if r["encoder"] == encoder]
        row = encoder_row(encoders[encoder], rows)
        by_encoder[encoder] = {"runs": [r["run"] for r in rows], **{
            key: {"mean": m, "std": s} for key, (m, s) in row.items()}}
        cells = " | ".join(f"{m:.3f} +- {s:.3f}" if not math.isnan(s) else f"{m:.3f}"
                           for m, s in row.values())
        print(f"| {encoder} | {len(rows)} | {cells} |")
    # The landscape the agents learn on: each move's reward against how far it goes.
    moves = [(abs(act["y_target"]), -reward) for lines in logs
             for line in lines
             for act, reward in zip(line["actions"], line["rewards"])]
    bins = [(0.0, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 1.0)]
    print()
    print("| abs y' of the move | moves | mean Cd over the move |")
    print("|---|---|---|")
    landscape = []
    for lo, hi in bins:
        cds = [cd for y, cd in moves if lo <= y < hi or (hi == 1.0 and y == 1.0)]
        landscape.append({"from": lo, "to": hi, "moves": len(cds), "mean_cd": mean(cds)})
        print(f"| {lo:.1f} - {hi:.1f} | {len(cds)} | {mean(cds):.3f} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(finite_or_none({"tail": tail, "runs": runs, "encoders": by_encoder,
                                      "moves_by_abs_y_target": landscape}),
                      f, indent=1, allow_nan=False)


if __name__ == "__main__":
    main()
