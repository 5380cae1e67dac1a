#!/usr/bin/python3
"""Figures of the solver validation suite written by `driver validate --out DIR`.

    tools/plot_validation.py DIR

Reads DIR/validation.json and each case's DIR/<case>/samples.h5; writes DIR/figures/:
  <case>.png        Cd(t) and Cl(t) with the transient and the averaging window marked, and the
                    lift spectrum (Hann window, 8x zero padding: the estimator of the table) with
                    the measured and the reference St
  convergence.png   agent Cd(t), Cl(t) of the two-cylinder case on both presets, overlaid
  mesh_<case>.png   the overset mesh (background and disc cells, drawn from the mesh's points and
                    faces in constant/polyMesh) round the cylinders, whole and close up
Uses Debian's python3-matplotlib, python3-numpy and python3-h5py (hence /usr/bin/python3).
"""
import json
import os
import re
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from foam_io import empty_patch, read_faces, read_labels, read_points  # noqa: E402

REFERENCE_ST = {"cylinder80": 0.153, "cylinder100": 0.167, "cylinder150": 0.183}


def spectrum(x, dt, pad=8):
    """Single-sided amplitude spectrum as driver/signal_stats.cpp computes it."""
    x = np.asarray(x, float) - np.mean(x)
    n = len(x)
    padded = 1
    while padded < n * pad:
        padded *= 2
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / max(n - 1, 1))
    a = np.abs(np.fft.rfft(x * w, padded)) * 2 / w.sum()
    return np.fft.rfftfreq(padded, dt), a


def plot_case(case, data_file, out):
    stats = case["statistics"]
    with h5py.File(data_file, "r") as f:
        t = f["time"][:]
        cd = f["agent_cd"][:]
        cl = f["agent_cl"][:]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), constrained_layout=True)
    for ax, y, label in ((axes[0], cd, "Cd"), (axes[1], cl, "Cl")):
        ax.plot(t, y, lw=0.8, color="k")
        ax.axvline(stats["transient"], color="tab:red", ls="--", lw=0.8, label="end of transient")
        if stats["periods"] > 0:
            ax.axvspan(stats["windowStart"], stats["windowEnd"], color="tab:blue", alpha=0.15,
                       label=f"averaging window ({stats['periods']} periods)")
        ax.set_ylabel(label)
        ax.set_xlabel("t U / D")
        ax.legend(loc="upper right", fontsize=8)
    if stats["cdMean"] is not None:
        axes[0].axhline(stats["cdMean"], color="tab:blue", lw=0.8)
    title = f"{case['name']}: {case['description']} ({case['preset']}, {case['cells']} cells)"
    axes[0].set_title(title, fontsize=10)
    ax = axes[2]
    if stats["periods"] > 0:
        inside = (t >= stats["windowStart"]) & (t <= stats["windowEnd"])
        dt = (t[-1] - t[0]) / (len(t) - 1)
        f, a = spectrum(cl[inside], dt)
        ax.plot(f, a, color="k", lw=0.8)
        ax.axvline(stats["strouhal"], color="tab:blue", lw=0.8,
                   label=f"measured St {stats['strouhal']:.4f}")
        ref = REFERENCE_ST.get(case["name"])
        if ref:
            ax.axvline(ref, color="tab:red", ls="--", lw=0.8, label=f"paper St {ref}")
        ax.set_xlim(0, 1.0)
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no whole lift period after the transient", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("f D / U")
    ax.set_ylabel("|Cl| spectrum")
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_convergence(cases, data_files, out):
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
    for case, path in zip(cases, data_files):
        with h5py.File(path, "r") as f:
            t = f["time"][:]
            label = f"{case['preset']} ({case['cells']} cells)"
            axes[0].plot(t, f["agent_cd"][:], lw=0.8, label=label)
            axes[1].plot(t, f["agent_cl"][:], lw=0.8, label=label)
    axes[0].set_ylabel("agent Cd")
    axes[1].set_ylabel("agent Cl")
    axes[1].set_xlabel("t U / D")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Mesh convergence: two fixed cylinders 6 D apart, Re 100", fontsize=10)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def parameter(case_dir, key):
    text = open(os.path.join(case_dir, "system", "caseParameters")).read()
    return re.search(rf"^{key}\s+([^;]+);", text, re.M).group(1).strip()


def plot_mesh(case_dir, title, out):
    mesh = os.path.join(case_dir, "constant", "polyMesh")
    points = read_points(os.path.join(mesh, "points"))
    faces = read_faces(os.path.join(mesh, "faces"))
    owner = read_labels(os.path.join(mesh, "owner"))
    start, n = empty_patch(os.path.join(mesh, "boundary"))
    background_cells = int(parameter(case_dir, "nCellsX")) * int(parameter(case_dir, "nCellsY"))
    polys, disc = [], []
    for i in range(start, start + n):
        p = points[faces[i]]
        if p[0, 2] > 0:  # one of the two empty sides
            polys.append(p[:, :2])
            disc.append(owner[i] >= background_cells)
    disc = np.array(disc)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), constrained_layout=True)
    for ax, (xlim, ylim) in zip(axes, (((-7, 15), (-6.5, 6.5)), ((-1.2, 1.8), (-1.2, 1.2)))):
        for mask, color, label in ((~disc, "0.55", "background"), (disc, "tab:blue", "discs")):
            ax.add_collection(PolyCollection([polys[k] for k in np.flatnonzero(mask)],
                                             facecolors="none", edgecolors=color, linewidths=0.3,
                                             label=label))
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_xlabel("x / D")
        ax.set_ylabel("y / D")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title, fontsize=10)
    axes[1].set_title("close to the (first) cylinder", fontsize=10)
    fig.savefig(out, dpi=150)
    plt.close(fig)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out_dir = sys.argv[1]
    report = json.load(open(os.path.join(out_dir, "validation.json")))
    figures = os.path.join(out_dir, "figures")
    os.makedirs(figures, exist_ok=True)
    convergence, meshes_done = [], set()
    for case in report["cases"]:
        case_dir = os.path.join(out_dir, case["name"])
        data = os.path.join(case_dir, "samples.h5")
        plot_case(case, data, os.path.join(figures, case["name"] + ".png"))
        if case["name"].startswith("convergence-"):
            convergence.append((case, data))
        geometry = "two" if case["name"].startswith("convergence-") else "single"
        key = (geometry, case["preset"])
        if key not in meshes_done:
            meshes_done.add(key)
            plot_mesh(case_dir, f"overset mesh of {case['name']} ({case['preset']}, "
                                f"{case['cells']} cells)",
                      os.path.join(figures, f"mesh_{case['name']}.png"))
    if convergence:
        plot_convergence([c for c, _ in convergence], [d for _, d in convergence],
                         os.path.join(figures, "convergence.png"))
    print("plot_validation: figures in", figures)


if __name__ == "__main__":
    main()
