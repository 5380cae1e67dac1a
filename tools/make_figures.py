#!/usr/bin/python3
"""Every figure of the paper (docs/paper.md section 9) that the given run folders allow,
collected in one folder with a Markdown gallery (OUT/README.md) that also lists what is still
missing and why.

    tools/make_figures.py --out docs/figures/reduced \\
        [--datasets runs/datasets/reduced] [--validation runs/validation/small [more ...]] \\
        [--pretrain runs/pretrain/reduced] [--perceive runs/perceive/reduced] \\
        [--rl runs/rl/reduced] [--sensitivity-data runs/datasets/reduced/test1.h5]

- flow_fixed.png, flow_oscillating.png: vorticity of the two-cylinder system at the last written
  time of the test4 (fixed obstacle) and train (moving obstacle) data-set cases (plot_flow.py)
- mesh_two_cylinders.png: the overset mesh of the test4 case (background and both disc meshes)
- validation_*.png: the validation suite's figures (Cd/Cl histories, spectra, overset mesh,
  mesh convergence), copied from VALIDATION/figures
- pretrain_loss.png, perceive_errors.png, perceive_trajectories.png: the learning stages' figures
- rl_curves.png, rl_trajectories.png, rl_snapshots.png: the RL figures
- sensitivity.png (+ .csv): `driver sensitivity` for the paper's six encoders (baseline and
  pretrained: at initialisation / after pretraining, after perception, after RL) as far as their
  weights exist
"""
import argparse
import glob
import json
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
DRIVER = os.path.join(HERE, "..", "build", "driver", "driver")


def latest_time(case):
    times = []
    for name in os.listdir(case):
        try:
            t = float(name)
        except ValueError:
            continue
        if t > 0 and os.path.exists(os.path.join(case, name, "U")):
            times.append((t, name))
    return max(times)[1] if times else None


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True)
    for name in ("datasets", "pretrain", "perceive", "rl", "sensitivity-data"):
        p.add_argument("--" + name)
    p.add_argument("--validation", nargs="+", help="driver validate folders (the first one's "
                   "figures keep their names, later ones are prefixed with the folder's name)")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    made, missing = [], []

    def copy(src, name, caption):
        if src and os.path.exists(src):
            shutil.copyfile(src, os.path.join(a.out, name))
            made.append((name, caption))
        else:
            missing.append((name, f"{src or 'no folder given'} not found"))

    def flow(case, name, caption):
        time = latest_time(case) if case and os.path.isdir(case) else None
        if time is None:
            missing.append((name, f"{case}: no written time" if case else "no --datasets given"))
            return
        result = subprocess.run(["/usr/bin/python3", os.path.join(HERE, "plot_flow.py"), case,
                                 time, os.path.join(a.out, name),
                                 "--title", f"{caption}, t = {float(time):g}"],
                                capture_output=True, text=True)
        if result.returncode == 0:
            made.append((name, f"{caption}, t = {float(time):g}"))
        else:
            missing.append((name, "plot_flow.py failed: " + result.stderr.strip()[-300:]))

    def mesh(case, name, caption):
        if not (case and os.path.isdir(os.path.join(case, "constant", "polyMesh"))):
            missing.append((name, f"{case}: no constant/polyMesh" if case else
                            "no --datasets given"))
            return
        import plot_validation  # matplotlib and h5py: only when a mesh is drawn
        plot_validation.plot_mesh(case, caption, os.path.join(a.out, name))
        made.append((name, caption))

    d = a.datasets
    flow(d and os.path.join(d, "test4"), "flow_fixed.png", "vorticity, fixed obstacle (test4)")
    flow(d and os.path.join(d, "train"), "flow_oscillating.png",
         "vorticity, randomly moving obstacle (train)")
    mesh(d and os.path.join(d, "test4"), "mesh_two_cylinders.png",
         "overset mesh of the two-cylinder case (test4)")
    # Validation folders: the first one's figures as validation_<name>.png, a later one's as
    # validation_<folder>_<name>.png (e.g. --validation runs/validation/small
    # runs/validation/convergence). The mesh-convergence figure is listed as missing until one
    # of them has it.
    have_convergence = False
    if not a.validation:
        missing.append(("validation_*.png", "no --validation folder given"))
    for i, folder in enumerate(a.validation or []):
        figures = sorted(glob.glob(os.path.join(folder, "figures", "*.png")))
        if not figures:
            missing.append((f"validation figures of {folder}", f"{folder}/figures not found"))
        label = os.path.basename(os.path.normpath(folder))
        prefix = "validation_" + ("" if i == 0 else label + "_")
        for png in figures:
            name = os.path.basename(png)[:-4]
            have_convergence = have_convergence or name == "convergence"
            copy(png, prefix + name + ".png", f"validation ({label}): {name}")
    if not have_convergence:
        missing.append(("validation_convergence.png", "no --validation folder has "
                        "figures/convergence.png (driver validate --cases convergence)"))
    copy(a.pretrain and os.path.join(a.pretrain, "loss.png"), "pretrain_loss.png",
         "pretraining losses")
    copy(a.perceive and os.path.join(a.perceive, "errors.png"), "perceive_errors.png",
         "obstacle perception: train/test error, pretrained vs baseline")
    copy(a.perceive and os.path.join(a.perceive, "trajectories.png"),
         "perceive_trajectories.png", "inferred vs real obstacle trajectories")
    copy(a.rl and os.path.join(a.rl, "rl.png"), "rl_curves.png", "RL learning curves")
    copy(a.rl and os.path.join(a.rl, "trajectories.png"), "rl_trajectories.png",
         "agent trajectories, first and last episode")
    copy(a.rl and os.path.join(a.rl, "snapshots.png"), "rl_snapshots.png",
         "vorticity and surface pressure early and late in training")

    # The six encoders of the paper's sensitivity figure, as far as they exist.
    models = ["baseline, initialisation=random:1"]
    if a.pretrain and os.path.exists(os.path.join(a.pretrain, "encoder.json")):
        models.append("pretrained, after pretraining=" + os.path.join(a.pretrain, "encoder.json"))
    for agent in ("baseline", "pretrained"):
        w = a.perceive and os.path.join(a.perceive, f"{agent}_seed1.json")
        if w and os.path.exists(w):
            models.append(f"{agent}, after perception={w}")
    for agent in ("baseline", "pretrained"):
        w = a.rl and os.path.join(a.rl, f"{agent}-seed0", "policy.json")
        if w and os.path.exists(w):
            models.append(f"{agent}, after RL={w}")
    data = a.sensitivity_data or (d and os.path.join(d, "test1.h5"))
    if len(models) > 1 and data and os.path.exists(data):
        out = os.path.join(a.out, "sensitivity")
        result = subprocess.run([DRIVER, "sensitivity", "--data", data, "--out", out,
                                 "--windows", "50", "--model"] + models,
                                capture_output=True, text=True)
        if result.returncode == 0:
            copy(os.path.join(out, "sensitivity.png"), "sensitivity.png",
                 f"sensitivity heat maps ({len(models)} encoders, {os.path.basename(data)})")
        else:
            missing.append(("sensitivity.png", result.stderr.strip()[-300:]))
    else:
        missing.append(("sensitivity.png", "needs trained weights (pretrain/perceive/rl) and data"))

    lines = ["# Figures", "", "Made by `tools/make_figures.py " + " ".join(sys.argv[1:]) + "`.", ""]
    for name, caption in made:
        lines += [f"## {caption}", "", f"![{caption}]({name})", ""]
    if missing:
        lines += ["## Not made", ""] + [f"- `{n}`: {why}" for n, why in missing] + [""]
    with open(os.path.join(a.out, "README.md"), "w") as f:
        f.write("\n".join(lines))
    print(f"make_figures: {len(made)} figures in {a.out}, {len(missing)} missing")


if __name__ == "__main__":
    main()
