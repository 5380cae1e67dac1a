#!/usr/bin/python3
"""The trend with mesh refinement of `driver validate` results (issue 5: "where a coarse preset
misses, show the trend with refinement").

For each case that has a paper value (cylinder100, oscillating), plots the relative error of every
quantity against the preset's cell count, one point per validation folder, with the target band
shaded, and prints the same numbers as a table.

    tools/plot_refinement.py OUT.png data/validation/small data/validation/medium \
        data/validation/paperCoarse data/validation/paperCoarse-osc

Each folder is read through its validation.json; a case found in several folders of the same
preset and time scheme is taken from the first one given, so pass the plain refinement series
(not the frequency or time-step studies) in order. A case run with another time scheme than Euler
(`validate --ddt-scheme backward`) is a series of its own, drawn with open squares, so the two
schemes can be compared at equal cell counts:

    tools/plot_refinement.py OUT.png ... data/validation/paperCoarse-osc \
        data/validation/paperCoarse-osc-backward
"""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CASES = [("cylinder100", "fixed cylinder, Re 100"), ("oscillating", "in-line oscillating, Re 100")]


def load_points(folders):
    """{case: {(quantity, ddtScheme): [(cells, preset, measured, paper, tolerance)]}} in the
    order given. Cases written before the scheme was recorded ran Euler."""
    points = {name: {} for name, _ in CASES}
    seen = set()
    for folder in folders:
        path = Path(folder) / "validation.json"
        if not path.is_file():
            sys.exit(f"{sys.argv[0]}: {path} not found (run driver validate into {folder} first)")
        for case in json.loads(path.read_text())["cases"]:
            name, scheme = case["name"], case.get("ddtScheme", "Euler")
            if name not in points or (name, case["preset"], scheme) in seen:
                continue
            seen.add((name, case["preset"], scheme))
            for q in case["quantities"]:
                if q.get("paper") is None or q.get("measured") is None:
                    continue
                points[name].setdefault((q["name"], scheme), []).append(
                    (case["cells"], case["preset"], q["measured"], q["paper"], q["tolerance"]))
    return points


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, folders = sys.argv[1], sys.argv[2:]
    points = load_points(folders)
    fig, axes = plt.subplots(1, len(CASES), figsize=(11, 4.2))
    for ax, (name, title) in zip(axes, CASES):
        colours = {}  # one colour per quantity, shared by its schemes
        # Euler first: it carries the band and the preset names.
        series = sorted(points[name].items(), key=lambda item: (item[0][1] != "Euler", item[0]))
        for index, ((qname, scheme), rows) in enumerate(series):
            rows.sort()
            cells = [r[0] for r in rows]
            errors = [100 * (r[2] / r[3] - 1) for r in rows]
            tol = 100 * rows[0][4]
            if scheme == "Euler":
                line, = ax.plot(cells, errors, "o-", label=f"{qname} (paper {rows[0][3]:g})")
                colours[qname] = line.get_color()
                ax.axhspan(-tol, tol, color=line.get_color(), alpha=0.08)
                ax.axhline(-tol, color=line.get_color(), lw=0.8, ls="--")
            else:
                line, = ax.plot(cells, errors, "s", mfc="none", ms=8, mew=1.5,
                                color=colours.get(qname), label=f"{qname}, {scheme}")
                colours.setdefault(qname, line.get_color())
            for r, e in zip(rows, errors):
                if index == 0:  # name the presets once per panel
                    ax.annotate(r[1], (r[0], e), textcoords="offset points", xytext=(0, 7),
                                ha="center", fontsize=8)
                print(f"{name:12s} {r[1]:12s} {scheme:8s} {r[0]:7d} cells  {qname:13s} {r[2]:.4f}  "
                      f"({e:+.1f}% of {r[3]:g}; target {tol:g}%)")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xscale("log")
        ax.set_xlabel("cells (log scale)")
        ax.set_ylabel("relative error vs paper [%]")
        ax.set_title(title)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("Validation vs mesh refinement (shaded: target bands; dashed: lower edge)")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
