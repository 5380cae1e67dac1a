#!/usr/bin/python3
"""The small mesh's reference levels against the medium mesh's (issue 22 item 7; docs/rl.md,
"The medium mesh's calibration"):

    tools/rl_calibration.py MEDIUM_OUT SMALL_OUT [--json FILE] [--figure FILE.png]

MEDIUM_OUT holds the references run on the medium mesh (`tools/campaign.sh start
rl-medium-calibration`: stationary-seed0 and random-seed0), SMALL_OUT the campaign's on the small
mesh (data/rl/campaign/runs or runs/rl-paperSmall/out). Both start from a developed flow of the
same length, and a reference's moves depend on its seed only, so each medium run is compared with
the small run of the same arm and seed over the same episodes: the same moves at the same flow
times (checked: `same_moves`). Per arm, fixed before the medium random run was read:
  - the time-weighted mean Cd over the medium run's episodes (`medium`) and the small run's over
    the same episodes (`small`), and their ratio medium / small;
  - the paired per-episode difference medium - small: its mean and 95% t interval
    (scipy.stats.t; descriptive: the episodes follow each other in one flow, so they are not
    independent and the interval is narrower than the uncertainty);
  - the same for the pressure-only Cd (`pressure`);
and per mesh the ratio stationary / random, the analogue of the paper's 0.37 / 0.57. The reading:
the small mesh's levels stand for the medium's within 5% if both ratios medium / small lie in
[0.95, 1.05]. --figure draws each episode's mean Cd on both meshes against flow time (Debian's
python3-matplotlib).
"""
import argparse
import json
import os
import sys

import numpy as np
from scipy import stats

ARMS = ("stationary", "random")


def read_log(folder):
    path = os.path.join(folder, "log.jsonl")
    if not os.path.isfile(path):
        sys.exit(f"rl_calibration: {path}: missing")
    with open(path) as f:
        lines = sorted((json.loads(l) for l in f if l.strip()), key=lambda l: l["episode"])
    if [l["episode"] for l in lines] != list(range(1, len(lines) + 1)):
        sys.exit(f"rl_calibration: {path}: episodes are not 1..{len(lines)}, each once")
    return lines


def weighted(lines, key):
    durations = np.array([l["t_end"] - l["t_start"] for l in lines])
    return float(np.dot([l[key] for l in lines], durations) / durations.sum())


def paired(medium, small, key):
    differences = np.array([m[key] - s[key] for m, s in zip(medium, small)])
    mean = float(differences.mean())
    if len(differences) < 2:
        return {"mean": mean, "ci95": None}
    half = stats.t.ppf(0.975, len(differences) - 1) * differences.std(ddof=1) / np.sqrt(
        len(differences))
    return {"mean": mean, "ci95": [mean - float(half), mean + float(half)]}


def same_moves(medium, small):
    for m, s in zip(medium, small):
        if len(m["actions"]) != len(s["actions"]):
            return False
        for a, b in zip(m["actions"], s["actions"]):
            if abs(a["y_target"] - b["y_target"]) > 1e-9 or abs(a["t_end"] - b["t_end"]) > 1e-9:
                return False
    return True


def compare(medium_out, small_out, arm):
    medium = read_log(os.path.join(medium_out, f"{arm}-seed0"))
    small = read_log(os.path.join(small_out, f"{arm}-seed0"))
    if len(small) < len(medium):
        sys.exit(f"rl_calibration: {small_out}/{arm}-seed0 has {len(small)} episodes, fewer than "
                 f"the medium run's {len(medium)}")
    small = small[:len(medium)]
    row = {"arm": arm, "seed": 0, "episodes": len(medium),
           "t": [medium[0]["t_start"], medium[-1]["t_end"]],
           "same_moves": same_moves(medium, small)}
    for name, key in (("cd", "mean_cd"), ("pressure", "mean_cd_pressure")):
        m, s = weighted(medium, key), weighted(small, key)
        row[name] = {"medium": m, "small": s, "ratio": m / s,
                     "paired_difference": paired(medium, small, key)}
    return row


def plot(medium_out, small_out, rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(ARMS), figsize=(10, 3.6))
    for ax, arm in zip(axes, ARMS):
        n = rows[arm]["episodes"]
        for out, mesh, style in ((medium_out, "medium", "o-"), (small_out, "small", "s--")):
            lines = read_log(os.path.join(out, f"{arm}-seed0"))[:n]
            ax.plot([(l["t_start"] + l["t_end"]) / 2 for l in lines], [l["mean_cd"] for l in lines],
                    style, ms=4, label=f"{mesh} mesh: {rows[arm]['cd'][mesh]:.3f}")
        ax.set_title(f"{arm} seed 0: the same moves on both meshes")
        ax.set_xlabel("flow time (episode midpoint)")
        ax.set_ylabel("episode mean Cd")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("medium_out")
    parser.add_argument("small_out")
    parser.add_argument("--json", help="write the comparison here")
    parser.add_argument("--figure", help="draw the episodes of both meshes here (PNG)")
    args = parser.parse_args()
    rows = {arm: compare(args.medium_out, args.small_out, arm) for arm in ARMS}
    meshes = {mesh: {"stationary_over_random": rows["stationary"]["cd"][mesh] /
                     rows["random"]["cd"][mesh]} for mesh in ("medium", "small")}
    within = all(0.95 <= rows[arm]["cd"]["ratio"] <= 1.05 for arm in ARMS)
    print("| arm | episodes | flow times | same moves | Cd medium | Cd small | ratio | "
          "paired difference [95%] | pressure Cd medium / small |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows.values():
        d = r["cd"]["paired_difference"]
        ci = "" if d["ci95"] is None else f" [{d['ci95'][0]:+.4f}, {d['ci95'][1]:+.4f}]"
        print(f"| {r['arm']} | {r['episodes']} | {r['t'][0]:g}-{r['t'][1]:g} | "
              f"{'yes' if r['same_moves'] else 'no'} | {r['cd']['medium']:.4f} | "
              f"{r['cd']['small']:.4f} | {r['cd']['ratio']:.3f} | {d['mean']:+.4f}{ci} | "
              f"{r['pressure']['medium']:.4f} / {r['pressure']['small']:.4f} |")
    for mesh, m in meshes.items():
        print(f"{mesh}: stationary / random = {m['stationary_over_random']:.3f}")
    print("the small mesh's levels stand for the medium's within 5%: "
          + ("yes" if within else "no"))
    if args.figure:
        plot(args.medium_out, args.small_out, rows, args.figure)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"references": list(rows.values()), "meshes": meshes,
                       "within_5_percent": within}, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
