#!/usr/bin/python3
"""Figures of `driver rl`: OUT/<encoder>-seed<S>/{log,trajectory}.jsonl -> PNGs.

    tools/plot_rl.py OUT

OUT/rl.png: mean agent Cd per episode, mean +- one standard deviation over the seeds of each
encoder (the paper's RL figure), with the random-motion reference (mean over all its episodes)
as a horizontal line. OUT/trajectories.png: the agent's y and Cd against time in the first and
the last episode of the first seed of each learning encoder. OUT/snapshots.png: vorticity and
the agent's surface pressure at the end of the first and the last kept snapshot of the same runs
(RUN/snapshots/, tools/plot_flow.py; OpenFOAM runs only).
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plot_flow  # noqa: E402

COLOURS = {"pretrained": "tab:red", "baseline": "tab:blue", "random": "tab:gray"}


def read_jsonl(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    runs = collections.defaultdict(list)  # encoder -> [(seed, folder, log rows)]
    for name in sorted(os.listdir(out)):
        rows = read_jsonl(os.path.join(out, name, "log.jsonl"))
        if rows:
            runs[rows[0]["encoder"]].append((rows[0]["seed"], name, rows))
    if not runs:
        sys.exit(f"{out}: no run folders with a log.jsonl")

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for encoder, items in sorted(runs.items()):
        curves = [np.array([r["mean_cd"] for r in rows]) for _, _, rows in items]
        if encoder == "random":
            level = float(np.mean(np.concatenate(curves)))
            ax.axhline(level, color=COLOURS["random"], ls="--",
                       label=f"random motion ({level:.3f})")
            continue
        # Runs of unequal length (one still going): the mean over the seeds present at each
        # episode, the band where at least two are.
        n = max(len(c) for c in curves)
        stack = np.full((len(curves), n), np.nan)
        for k, c in enumerate(curves):
            stack[k, :len(c)] = c
        present = np.sum(~np.isnan(stack), axis=0)
        mean = np.nanmean(stack, axis=0)
        std = np.where(present > 1, np.nanstd(stack, axis=0), np.nan)
        episodes = np.arange(1, n + 1)
        colour = COLOURS.get(encoder)
        label = f"{encoder} ({len(curves)} seeds"
        if present[-1] < len(curves):
            label += f"; {present[-1]} after episode {min(len(c) for c in curves)}"
        ax.plot(episodes, mean, color=colour, lw=2, label=label + ")")
        if len(curves) > 1:
            ax.fill_between(episodes, mean - std, mean + std, color=colour, alpha=0.2)
    ax.set_xlabel("episode")
    ax.set_ylabel("mean agent $C_d$ over the episode")
    ax.set_title("PPO drag reduction: mean $\\pm$ one std over seeds")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "rl.png"), dpi=130)
    plt.close(fig)

    learners = [(e, items[0]) for e, items in sorted(runs.items()) if e != "random"]
    if not learners:
        return
    fig, axes = plt.subplots(2, len(learners), figsize=(6 * len(learners), 5.5), squeeze=False,
                             sharex="col")
    for column, (encoder, (seed, folder, rows)) in enumerate(learners):
        traj = read_jsonl(os.path.join(out, folder, "trajectory.jsonl"))
        if not traj:
            continue
        first, last = traj[0], traj[-1]
        for row, what, label in ((0, "agent_y", "agent $y/D$"), (1, "agent_cd", "agent $C_d$")):
            ax = axes[row][column]
            for episode, style in ((first, "-"), (last, "-")):
                t = np.array(episode["time"]) - episode["time"][0]
                ax.plot(t, episode[what], style, lw=1.2,
                        label=f"episode {episode['episode']}")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{encoder}, seed {seed}: first and last episode")
                ax.legend()
        axes[1][column].set_xlabel("time since the episode start")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "trajectories.png"), dpi=130)
    plt.close(fig)
    plot_snapshots(out, learners)


def plot_snapshots(out, learners):
    """Vorticity + surface pressure early and late in training (first and last snapshot)."""
    panels = []  # (encoder, seed, snapshot dir, taps)
    for encoder, (seed, folder, _) in learners:
        root = os.path.join(out, folder, "snapshots")
        if not os.path.isdir(root):
            continue
        kept = []
        for name in os.listdir(root):
            taps_file = os.path.join(root, name, "taps.json")
            if os.path.exists(taps_file) and os.path.isdir(os.path.join(root, name, "constant")):
                with open(taps_file) as f:
                    kept.append((json.load(f)["episode"], os.path.join(root, name)))
        kept.sort()
        for episode, path in (kept[:1] + kept[-1:] if len(kept) > 1 else kept):
            panels.append((encoder, seed, episode, path))
    if not panels:
        return
    fig, axes = plt.subplots(len(panels), 2, figsize=(13, 3.6 * len(panels)), squeeze=False,
                             gridspec_kw={"width_ratios": [2.6, 1]})
    for row, (encoder, seed, episode, path) in enumerate(panels):
        with open(os.path.join(path, "taps.json")) as f:
            time = json.load(f)["time"]
        cs, _ = plot_flow.draw_vorticity(axes[row][0], path, time)
        axes[row][0].set_title(f"{encoder}, seed {seed}: end of episode {episode}, t = {time:g}",
                               fontsize=10)
        fig.colorbar(cs, ax=axes[row][0], label="$\\omega_z$ D / U", shrink=0.85,
                     ticks=[-5, 0, 5])
        plot_flow.draw_taps(axes[row][1], os.path.join(path, "taps.json"))
    fig.tight_layout()
    fig.savefig(os.path.join(out, "snapshots.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
