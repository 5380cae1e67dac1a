#!/usr/bin/python3
"""Figures of `driver perceive`: RUN/log.jsonl and RUN/predictions.json -> PNGs.

    tools/plot_perceive.py RUN

RUN/errors.png: train and mean test MSE against the step, pretrained vs baseline (the paper's
loss figure); each seed thin, the mean over seeds thick. RUN/trajectories.png: inferred vs real
obstacle y on each test set, at each agent's step of minimum mean test error (first seed).
Uses Debian's python3-matplotlib and numpy (hence /usr/bin/python3).
"""
import collections
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLOURS = {"pretrained": "tab:red", "baseline": "tab:blue"}


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    run = sys.argv[1]
    with open(os.path.join(run, "log.jsonl")) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    with open(os.path.join(run, "predictions.json")) as f:
        predictions = json.load(f)

    curves = collections.defaultdict(lambda: collections.defaultdict(list))
    for r in rows:
        curves[r["agent"]][r["seed"]].append(r)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for agent, seeds in curves.items():
        colour = COLOURS.get(agent, None)
        for key, axis in (("train_mse", left), ("test_mse_mean", right)):
            series = []
            for seed, rs in sorted(seeds.items()):
                steps = [r["step"] for r in rs]
                values = [r[key] for r in rs]
                axis.plot(steps, values, color=colour, alpha=0.3, lw=0.8)
                series.append(values)
            n = min(len(s) for s in series)
            mean = np.mean([s[:n] for s in series], axis=0)
            axis.plot(steps[:n], mean, color=colour, lw=2, label=f"{agent} (mean of {len(series)} seeds)")
    for axis, title in ((left, "train MSE"), (right, "mean test MSE")):
        axis.set_yscale("log")
        axis.set_xlabel("step")
        axis.set_title(title)
        axis.grid(alpha=0.3, which="both")
        axis.legend()
    left.set_ylabel("MSE of obstacle y (D^2)")
    fig.tight_layout()
    fig.savefig(os.path.join(run, "errors.png"), dpi=120)

    tests = predictions["tests"]
    fig, axes = plt.subplots(len(tests), 1, figsize=(10, 2.4 * len(tests)), squeeze=False)
    for axis, (name, t) in zip(axes[:, 0], tests.items()):
        axis.plot(t["time"], t["obstacle_y"], color="black", lw=1.2, label="real")
        for agent, runs in predictions["agents"].items():
            if not runs:
                continue
            best = runs[0]
            axis.plot(t["label_time"], best["prediction"][name], color=COLOURS.get(agent), lw=0.9,
                      label=f"{agent} (seed {best['seed']}, step {best['step']}, "
                            f"MSE {best['test_mse'][name]:.4f})")
        axis.set_title(name, fontsize=9)
        axis.set_ylabel("obstacle y (D)")
        axis.legend(fontsize=7, loc="upper right")
        axis.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (D/U)")
    fig.tight_layout()
    fig.savefig(os.path.join(run, "trajectories.png"), dpi=120)


if __name__ == "__main__":
    main()
