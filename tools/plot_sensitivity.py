#!/usr/bin/python3
"""Heat maps of `driver sensitivity`: OUT/sensitivity.json -> OUT/sensitivity.png.

    tools/plot_sensitivity.py OUT

One panel per model: the sensitivity S_i of h_t to tap i drawn as a coloured ring on the
cylinder's circumference (tap 0, the upstream stagnation point, on the left, facing the flow;
taps counter-clockwise), all panels on one colour scale [0, 1], the flow direction as an arrow.
Uses Debian's python3-matplotlib and numpy (hence /usr/bin/python3).
"""
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Wedge  # noqa: E402


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    with open(os.path.join(out, "sensitivity.json")) as f:
        result = json.load(f)
    models = result["models"]
    taps = result["taps"]
    columns = min(3, len(models))
    rows = math.ceil(len(models) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 4.2 * rows), squeeze=False)
    cmap = plt.get_cmap("inferno")
    norm = matplotlib.colors.Normalize(0, 1)
    for k, model in enumerate(models):
        ax = axes[k // columns][k % columns]
        s = np.array(model["sensitivity"])
        wedges = []
        for i in range(taps):
            # tap i at theta_i = 2 pi i / taps from the upstream point (-x), counter-clockwise
            centre = 180.0 + 360.0 * i / taps
            wedges.append(Wedge((0, 0), 1.0, centre - 180.0 / taps, centre + 180.0 / taps,
                                width=0.28))
        ring = PatchCollection(wedges, cmap=cmap, norm=norm)
        ring.set_array(s)
        ax.add_collection(ring)
        ax.add_patch(Circle((0, 0), 0.72, facecolor="0.92", edgecolor="0.5"))
        ax.plot([-1.0], [0.0], marker=">", color="tab:cyan", ms=9)  # stagnation point, tap 0
        ax.annotate("", xy=(-1.15, 0), xytext=(-1.75, 0),
                    arrowprops=dict(arrowstyle="->", color="tab:blue", lw=2))
        ax.text(-1.75, 0.12, "flow", color="tab:blue", fontsize=9)
        ax.set_xlim(-1.85, 1.2)
        ax.set_ylim(-1.2, 1.2)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title(model["label"], fontsize=10)
    for k in range(len(models), rows * columns):
        axes[k // columns][k % columns].axis("off")
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes, shrink=0.7,
                 label="sensitivity $S_i$ (max 1)")
    fig.suptitle(f"d h / d p over {result['windows_used']} windows of {result['window']} frames "
                 f"({os.path.basename(result['data'])})", fontsize=10)
    fig.savefig(os.path.join(out, "sensitivity.png"), dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
