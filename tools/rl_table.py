#!/usr/bin/python3
"""The table of an RL output folder (`driver rl --out OUT`), from each run's log.jsonl:

    tools/rl_table.py OUT [--tail K] [--json FILE]

One Markdown row per run folder (OUT/<encoder>-seed<S>/), then one per encoder over its seeds:
episodes done; mean agent Cd over the first K, the last K (default: a fifth of the longest run)
and all episodes; the lowest episode; the mean |y_target| of the first and the last K episodes'
moves (how far the agent strays from the centreline, into the obstacle's shielding wake or out
of it); wall time, simulated units and
the learner's share of the wall time (sum of learner_s over sum of wall_s). The encoder rows give
mean +- sample std over runs (random motion: the mean of all its episodes is the reference).
Last, every move of every run binned by |y_target|: the drag landscape the agents learn on.
Standard library only.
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


def read_lines(folder):
    with open(os.path.join(folder, "log.jsonl")) as f:
        return [json.loads(line) for line in f if line.strip()]


def run_row(folder, lines, tail):
    cd = [line["mean_cd"] for line in lines]
    k = min(tail, len(cd))

    def stray(episodes):
        return mean([abs(a["y_target"]) for line in episodes for a in line["actions"]])

    wall = sum(line["wall_s"] for line in lines)
    learner = sum(line.get("learner_s", 0.0) for line in lines)
    return {
        "run": os.path.basename(folder),
        "encoder": lines[0]["encoder"],
        "seed": lines[0]["seed"],
        "episodes": len(cd),
        "first": mean(cd[:k]),
        "last": mean(cd[-k:]),
        "all": mean(cd),
        "min": min(cd),
        "first_abs_y_target": stray(lines[:k]),
        "last_abs_y_target": stray(lines[-k:]),
        "wall_min": wall / 60,
        "units": lines[-1]["t_end"] - lines[0]["t_start"],
        "learner_share": learner / wall if wall > 0 else 0.0,
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out")
    p.add_argument("--tail", type=int, default=0)
    p.add_argument("--json")
    a = p.parse_args()
    if not os.path.isdir(a.out):
        sys.exit(f"{a.out}: not a folder (give the --out folder of driver rl)")
    folders = sorted(os.path.join(a.out, d) for d in os.listdir(a.out)
                     if os.path.exists(os.path.join(a.out, d, "log.jsonl")))
    if not folders:
        sys.exit(f"{a.out}: no run folder with a log.jsonl")
    logs = {folder: read_lines(folder) for folder in folders}
    logs = {folder: lines for folder, lines in logs.items() if lines}
    if not logs:
        sys.exit(f"{a.out}: every log.jsonl is empty")
    tail = a.tail or max(1, max(len(lines) for lines in logs.values()) // 5)
    runs = [run_row(folder, lines, tail) for folder, lines in logs.items()]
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
    encoders = {}
    for r in runs:
        encoders.setdefault(r["encoder"], []).append(r)
    summary = {}
    for encoder, rs in sorted(encoders.items()):
        row = {key: (mean([r[key] for r in rs]), spread([r[key] for r in rs]))
               for key in ("first", "last", "all")}
        summary[encoder] = {"runs": [r["run"] for r in rs], **{
            key: {"mean": m, "std": s} for key, (m, s) in row.items()}}
        cells = " | ".join(f"{m:.3f} +- {s:.3f}" if not math.isnan(s) else f"{m:.3f}"
                           for m, s in row.values())
        print(f"| {encoder} | {len(rs)} | {cells} |")
    # The landscape the agents learn on: each move's reward against how far it goes.
    moves = [(abs(act["y_target"]), -reward) for lines in logs.values()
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
            json.dump(finite_or_none({"tail": tail, "runs": runs, "encoders": summary,
                                      "moves_by_abs_y_target": landscape}),
                      f, indent=1, allow_nan=False)


if __name__ == "__main__":
    main()
