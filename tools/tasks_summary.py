#!/usr/bin/python3
"""Issue 26's table: one perception, many tasks. Gathers the task rows that the perception
studies (`perception_study.py analyse`: its summary's `tasks`) and the RL campaigns
(`rl_campaign.py`: its summary's `task`) wrote, into one file.

    tools/tasks_summary.py --perception SUMMARY.json ... --rl SUMMARY-CAMPAIGN.json ... --out FILE

FILE (data/tasks/summary.json) holds `tasks`, each: `name`, `kind` (perception or rl), `metric`,
`pretrained`, `baseline` (the arms' means), `ratio` (baseline / pretrained: above 1, pretraining
helps, as every metric is an error or a cost), `ci95`, `p`, `seeds` and `source` (the file it
came from), and `complete`: every source had every planned seed, and the table has both kinds
(issue 26's claim is about perception and RL tasks; a file with one kind only is partial).
"""
import argparse
import json
import sys
from pathlib import Path

FIELDS = ("name", "kind", "metric", "pretrained", "baseline", "ratio", "ci95", "p")


def row(task, path):
    return {**{k: task[k] for k in FIELDS}, "seeds": task["seeds"], "source": str(path)}


def perception_rows(path):
    s = json.loads(Path(path).read_text())
    return [row(t, path) for t in s["tasks"]], bool(s["complete"])


def rl_rows(path):
    return [row(json.loads(Path(path).read_text())["task"], path)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--perception", nargs="*", default=[], help="perception_study summaries")
    parser.add_argument("--rl", nargs="*", default=[], help="rl_campaign summaries")
    parser.add_argument("--expect-rl-seeds", type=int, default=3,
                        help="seeds an RL task needs to count as complete")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    tasks, complete = [], True
    for path in args.perception:
        rows, done = perception_rows(path)
        tasks += rows
        complete &= done
    for path in args.rl:
        rows = rl_rows(path)
        tasks += rows
        complete &= all(len(r["seeds"]) >= args.expect_rl_seeds for r in rows)
    if not tasks:
        sys.exit("tasks_summary: no --perception or --rl summary given")
    complete &= bool(args.perception) and bool(args.rl)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"tasks": tasks, "complete": complete}, indent=1) + "\n")
    for t in tasks:
        ratio = "-" if t["ratio"] is None else f"{t['ratio']:.3f}"
        print(f"{t['kind']:>10}  {t['name']:<40} ratio {ratio}  seeds {len(t['seeds'])}")
    print(f"wrote {out}" + ("" if complete else " (partial: a kind or a seed is missing)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
