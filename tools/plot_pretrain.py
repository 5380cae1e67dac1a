#!/usr/bin/python3
"""Loss curves of `driver pretrain`: RUN/loss.jsonl -> PNG.

    tools/plot_pretrain.py RUN/loss.jsonl RUN/loss.png

Top: training and validation loss -(cos1 + cos2) (-2 = perfect prediction of z_{t+1}, z_{t+2}).
Bottom: collapse signal (about 1 for z spread over the sphere, 0 for a collapsed encoder) and
the learning rate. Uses Debian's python3-matplotlib (hence /usr/bin/python3).
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    if not rows:
        sys.exit(sys.argv[1] + ": no lines")
    def series(key):
        return [(r["step"], r[key]) for r in rows if r.get(key) is not None]

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for key, label in (("train_loss", "train (mean over the logged steps)"), ("val_loss", "validation")):
        if series(key):
            top.plot(*zip(*series(key)), label=label)
    losses = [v for key in ("train_loss", "val_loss") for _, v in series(key)]
    top.set_ylim(-2.05, max(0.1, max(losses) + 0.05))
    top.set_ylabel("loss  -(cos1 + cos2)")
    top.legend()
    top.grid(alpha=0.3)
    top.set_title("Self-supervised pretraining")
    for key, label in (("collapse", "collapse signal (train)"), ("val_collapse", "collapse signal (validation)")):
        if series(key):
            bottom.plot(*zip(*series(key)), label=label)
    bottom.set_ylabel("collapse signal")
    bottom.set_xlabel("step")
    bottom.grid(alpha=0.3)
    lr = bottom.twinx()
    lr.plot(*zip(*series("lr")), color="grey", ls=":", label="learning rate")
    lr.set_ylabel("learning rate")
    lines = bottom.get_legend_handles_labels()
    more = lr.get_legend_handles_labels()
    bottom.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8)
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=120)


if __name__ == "__main__":
    main()
