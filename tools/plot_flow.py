#!/usr/bin/python3
"""Vorticity of a two-cylinder (or single-cylinder) case at one written time, with the agent's
surface pressure beside it.

    tools/plot_flow.py CASE TIME OUT.png [--title TEXT] [--taps TAPS.json]

Runs OpenFOAM's `postProcess -func vorticity` and `-func writeCellCentres` in CASE for TIME when
their fields are not there yet (through the case's caseEnvironment), then draws omega_z on the
cells the overset solver computed (cellTypes 0: the holes and the interpolated cells of each mesh
are left out), mesh by mesh (zoneID: the background, then the disc meshes on top), the cylinders at their positions at TIME (centroids of their wall patches), and,
with --taps (e.g. an RL snapshot's taps.json), the pressure of the 200 taps at TIME against the
angle from the upstream stagnation point. Uses Debian's python3-matplotlib and numpy.
"""
import argparse
import json
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.tri as mtri  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from foam_io import read_field  # noqa: E402

CYLINDER_PATCHES = ("agent", "obstacle", "cylinder")


def time_folder(case, time):
    """The folder of TIME in CASE (names may carry rounding, e.g. 439.999999999856186)."""
    best = None
    for name in os.listdir(case):
        try:
            t = float(name)
        except ValueError:
            continue
        if abs(t - float(time)) < 1e-6 and os.path.isdir(os.path.join(case, name)):
            best = name
    if best is None:
        sys.exit(f"{case}: no time folder {time}")
    return best


def ensure_fields(case, folder):
    for field, function in (("vorticity", "vorticity"), ("C", "writeCellCentres")):
        if not os.path.exists(os.path.join(case, folder, field)):
            log = os.path.join(case, f"log.postProcess.{function}")
            with open(log, "w") as out:
                subprocess.run(["/bin/sh", "-c", ". ./caseEnvironment && postProcess -func "
                                f"{function} -time {folder}"], cwd=case, stdout=out,
                               stderr=subprocess.STDOUT, check=True)


def zone_triangulation(x, y, cylinders):
    """Delaunay triangles of one mesh's cell centres, without the ones that bridge a gap (the
    holes, the outside of a disc mesh) or lie inside a cylinder."""
    tri = mtri.Triangulation(x, y)
    tx, ty = x[tri.triangles].mean(axis=1), y[tri.triangles].mean(axis=1)
    edges = np.max([np.hypot(x[tri.triangles[:, i]] - x[tri.triangles[:, (i + 1) % 3]],
                             y[tri.triangles[:, i]] - y[tri.triangles[:, (i + 1) % 3]])
                    for i in range(3)], axis=0)
    mask = edges > 1.2
    for cx, cy in cylinders.values():
        mask |= np.hypot(tx - cx, ty - cy) < 0.5
    tri.set_mask(mask)
    return tri


def draw_vorticity(ax, case, time, limit=5.0, xlim=(-2.5, 16), ylim=(-4, 4)):
    """omega_z contours on ax; returns the cylinder centres {patch: (x, y)}.

    The overset meshes overlap widely (a disc mesh of radius ~3.8 D round each cylinder, and the
    background under it is computed too, only a few cells near the walls are holes), so the cell
    centres of all meshes together interleave and one triangulation of them all mixes two
    solutions into speckles. Each mesh (zoneID) is drawn on its own instead: the background first,
    then the disc meshes on top, the finer solution where they overlap."""
    folder = time_folder(case, time)
    ensure_fields(case, folder)
    omega, _ = read_field(os.path.join(case, folder, "vorticity"))
    centres, patches = read_field(os.path.join(case, folder, "C"))
    computed = np.ones(len(centres), bool)
    types_file = os.path.join(case, folder, "cellTypes")
    if os.path.exists(types_file):
        computed = read_field(types_file)[0] == 0
    zones = np.zeros(len(centres))
    zone_file = os.path.join(case, folder, "zoneID")
    if os.path.exists(zone_file):
        zones = read_field(zone_file)[0]
    cylinders = {name: patches[name][:, :2].mean(axis=0)
                 for name in CYLINDER_PATCHES if name in patches}
    levels = np.linspace(-limit, limit, 41)
    cs = None
    for zone in np.unique(zones):  # zone 0, the background, first
        keep = computed & (zones == zone)
        x, y, w = centres[keep, 0], centres[keep, 1], omega[keep, 2]
        cs = ax.tricontourf(zone_triangulation(x, y, cylinders), np.clip(w, -limit, limit),
                            levels=levels, cmap="RdBu_r", extend="both")
    for cx, cy in cylinders.values():
        ax.add_patch(plt.Circle((cx, cy), 0.5, facecolor="0.75", edgecolor="k", lw=0.8))
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel("x / D")
    ax.set_ylabel("y / D")
    return cs, cylinders


def draw_taps(ax, taps_file):
    with open(taps_file) as f:
        taps = json.load(f)
    p = np.array(taps["frames"][-1])
    theta = 360.0 * np.arange(len(p)) / len(p)
    ax.plot(theta, p, color="tab:red")
    ax.set_xlabel("tap angle from the upstream stagnation point (deg)")
    ax.set_ylabel("kinematic pressure p")
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 90))
    ax.grid(alpha=0.3)
    ax.set_title(f"agent surface pressure, t = {taps['time']:g}", fontsize=10)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("case")
    parser.add_argument("time")
    parser.add_argument("out")
    parser.add_argument("--title", default="")
    parser.add_argument("--taps")
    args = parser.parse_args()
    if args.taps:
        fig, (ax, side) = plt.subplots(1, 2, figsize=(13, 3.8),
                                       gridspec_kw={"width_ratios": [2.6, 1]})
    else:
        fig, ax = plt.subplots(figsize=(9, 3.8))
    cs, _ = draw_vorticity(ax, args.case, args.time)
    fig.colorbar(cs, ax=ax, label="$\\omega_z$ D / U", shrink=0.85, ticks=[-5, 0, 5])
    ax.set_title(args.title or f"vorticity, t = {float(args.time):g}", fontsize=10)
    if args.taps:
        draw_taps(side, args.taps)
    fig.tight_layout()
    fig.savefig(args.out, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()
