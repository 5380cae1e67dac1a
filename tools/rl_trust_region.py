#!/usr/bin/python3
"""How far the learners' PPO updates went, from their logs: per block of episodes, the median over
every learner's updates of the logged approx KL and clip fraction, and the largest update.

    tools/rl_trust_region.py RUNS [--blocks 20] [--json OUT.json]

RUNS holds one folder per run (<encoder>-seed<S>/log.jsonl); the learners are the runs whose log
lines carry `approx_kl` (the references do not update). The logged approx KL of the campaigns'
binaries is the mean over an update's minibatch steps of the KL each minibatch measured before its
step, so the KL of the whole update, after its last step, is larger than the number read here."""
import argparse
import json
import statistics
import sys
from pathlib import Path


def read_learners(runs):
    learners = {}
    for log in sorted(Path(runs).glob("*/log.jsonl")):
        lines = [json.loads(text) for text in log.read_text().splitlines() if text.strip()]
        if lines and "approx_kl" in lines[0]:
            learners[log.parent.name] = lines
    return learners


def trust_region(learners, block):
    last = max(line["episode"] for lines in learners.values() for line in lines)
    blocks = []
    for first in range(1, last + 1, block):
        end = min(first + block - 1, last)
        kl = [l["approx_kl"] for lines in learners.values() for l in lines if first <= l["episode"] <= end]
        clip = [l["clip_fraction"] for lines in learners.values() for l in lines
                if first <= l["episode"] <= end]
        blocks.append({"episodes": [first, end], "updates": len(kl),
                       "median_approx_kl": statistics.median(kl),
                       "median_clip_fraction": statistics.median(clip)})
    run, line = max(((name, l) for name, lines in learners.items() for l in lines),
                    key=lambda item: item[1]["approx_kl"])
    return {"runs": sorted(learners), "blocks": blocks,
            "largest": {"run": run, "episode": line["episode"], "approx_kl": line["approx_kl"],
                        "clip_fraction": line["clip_fraction"]}}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs")
    parser.add_argument("--blocks", type=int, default=20, help="episodes a block")
    parser.add_argument("--json", help="write the result here")
    args = parser.parse_args()
    learners = read_learners(args.runs)
    if not learners:
        sys.exit(f"rl_trust_region: no learner's log.jsonl under {args.runs}")
    result = trust_region(learners, args.blocks)
    for b in result["blocks"]:
        print(f"episodes {b['episodes'][0]}-{b['episodes'][1]}: median approx KL "
              f"{b['median_approx_kl']:.4f}, clip fraction {b['median_clip_fraction']:.3f} "
              f"({b['updates']} updates)")
    big = result["largest"]
    print(f"largest: {big['approx_kl']:.3f} ({big['run']} episode {big['episode']})")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
