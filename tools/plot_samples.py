#!/usr/bin/python3
"""Plot what the agent's pressure taps sampled: a data file written by `driver simulate`.

    tools/plot_samples.py DATA.h5 OUT.png [--case CASE_DIR]

Panels: surface pressure p(theta, t) round the agent; Cd and Cl of both cylinders; the agent's and
obstacle's y. With --case, the commanded trajectories from CASE/commands/*.txt are drawn beside
the measured positions (they should coincide).
Uses Debian's python3-matplotlib and python3-h5py (hence /usr/bin/python3).
"""
import argparse
import json
import math
import os

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_commands(path):
    """Moves (tStart, tEnd, yTarget) of a command file (docs/formats.md)."""
    moves = []
    with open(path) as f:
        for line in f:
            fields = line.split()
            if not fields or fields[0].startswith("#"):
                continue
            moves.append(tuple(float(x) for x in fields[1:4]))
    return moves


def commanded_position(moves, y0, t):
    """Half-cosine position of a chain of moves at times t (holds between moves)."""
    y = np.full_like(t, y0, dtype=float)
    current = y0
    for t0, t1, target in moves:
        inside = (t > t0) & (t < t1)
        s = (t[inside] - t0) / (t1 - t0)
        y[inside] = current + (target - current) * 0.5 * (1 - np.cos(math.pi * s))
        y[t >= t1] = target
        current = target
    return y


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("out")
    parser.add_argument("--case", help="case folder, to overlay the commanded trajectories")
    args = parser.parse_args()

    with h5py.File(args.data, "r") as f:
        t = f["time"][:]
        p = f["p"][:]
        series = {k: f[k][:] for k in ("agent_y", "obstacle_y", "agent_cd", "agent_cl",
                                       "obstacle_cd", "obstacle_cl")}
    if len(t) == 0:
        raise SystemExit(f"{args.data}: no samples to plot")
    n_taps = p.shape[1]

    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1, 1]})
    theta = np.arange(n_taps) * 360.0 / n_taps
    image = axes[0].pcolormesh(t, theta, p.T, shading="auto", cmap="RdBu_r")
    axes[0].set_ylabel("tap angle from stagnation point (deg, ccw)")
    axes[0].set_title(f"agent surface pressure p/rho, {n_taps} taps, {len(t)} samples")
    fig.colorbar(image, ax=axes[0], pad=0.01)

    axes[1].plot(t, series["agent_cd"], label="agent Cd")
    axes[1].plot(t, series["agent_cl"], label="agent Cl")
    if np.isfinite(series["obstacle_cd"]).any():
        axes[1].plot(t, series["obstacle_cd"], label="obstacle Cd", alpha=0.7)
        axes[1].plot(t, series["obstacle_cl"], label="obstacle Cl", alpha=0.7)
    axes[1].set_ylabel("force coefficient")
    axes[1].legend(ncol=4, fontsize=8)
    axes[1].grid(alpha=0.3)

    axes[2].plot(t, series["agent_y"], label="agent y (measured)")
    if np.isfinite(series["obstacle_y"]).any():
        axes[2].plot(t, series["obstacle_y"], label="obstacle y (measured)")
    if args.case:
        for body, style in (("agent", "k--"), ("obstacle", "r:")):
            path = os.path.join(args.case, "commands", f"{body}.txt")
            if os.path.exists(path):
                y0 = 0.0
                info = os.path.join(args.case, "perceptfoam.json")
                if body == "agent" and os.path.exists(info):
                    with open(info) as f:
                        y0 = json.load(f)["config"]["agent"]["y0"]
                axes[2].plot(t, commanded_position(read_commands(path), y0, t), style,
                             label=f"{body} y (commanded)")
    axes[2].set_ylabel("y / D")
    axes[2].set_xlabel("time (D/U)")
    axes[2].legend(ncol=2, fontsize=8)
    axes[2].grid(alpha=0.3)

    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"plot_samples: wrote {args.out}")


if __name__ == "__main__":
    main()
