#!/usr/bin/python3
"""Write docs/results.md from the summaries committed under data/, so that no number in it can
drift from the file it comes from.

    tools/make_results_doc.py            # (re)write docs/results.md
    tools/make_results_doc.py --check    # exit 1 if docs/results.md is not what it would write

Every number on the page is read (or computed by a formula stated beside it) from a committed
file, and every table names its source. The only numbers written here are the paper's own
results, quoted beside ours (PAPER below), and presentation choices (how many episodes make "the
last fifth", window lengths, sector bounds). The ctest test `tools.results_doc` runs --check, so a
changed summary without a regenerated page fails CI.

Needs Debian's python3-numpy, python3-h5py and python3-scipy (run with /usr/bin/python3).
"""
import argparse
import csv
import json
import math
import sys
from pathlib import Path

import h5py
import numpy as np
from scipy import stats

from rl_table import current_keys  # summary.json of older rl runs read with today's keys

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
PAGE = ROOT / "docs" / "results.md"

# The paper's results that ours are compared with (docs/paper.md sections 5 and 6). The
# validation targets are not here: the driver writes them into each validation.json.
PAPER = {
    "perception_min_test_mse": {"pretrained": 0.0432, "baseline": 0.0696},
    "rl_random_cd": 0.57,
    "rl_pretrained_cd_after_100_episodes": 0.37,
}


# The anchors of docs/paper.md's sections, which map the paper and our choices to the code.
PAPER_SECTIONS = {
    1: "1-fluid-environment", 2: "2-data-sets", 3: "3-perception-network", 4: "4-pretraining",
    5: "5-obstacle-perception", 6: "6-drag-reduction-by-ppo", 7: "7-sensitivity-maps",
    8: "8-solver-validation", 9: "9-figures",
}


def paper_ref(*sections):
    """A link to docs/paper.md's section(s), as the page shows it."""
    links = [f"[paper.md section {n}](paper.md#{PAPER_SECTIONS[n]})" for n in sections]
    return ", ".join(links)


# ---- Small helpers ----

def rel(path):
    """A path as the page shows it: relative to the repository root."""
    return Path(path).relative_to(ROOT).as_posix()


def read_json(path):
    with open(path) as f:
        return json.load(f)


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def pct(x, digits=1):
    return f"{100 * x:+.{digits}f}%"


def mean_std(values):
    """Mean and sample standard deviation (nan for one value)."""
    values = list(values)
    m = sum(values) / len(values)
    s = math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1)) if len(values) > 1 \
        else float("nan")
    return m, s


def pm(m, s, digits=3):
    return f"{m:.{digits}f}" if math.isnan(s) else f"{m:.{digits}f} +- {s:.{digits}f}"


class Page:
    """The Markdown page, built top to bottom."""

    def __init__(self):
        self.lines = []

    def add(self, *paragraphs):
        for paragraph in paragraphs:
            self.lines += [paragraph, ""]

    def table(self, header, rows, sources):
        self.lines.append("| " + " | ".join(header) + " |")
        self.lines.append("|" + "---|" * len(header))
        for row in rows:
            self.lines.append("| " + " | ".join(str(cell) for cell in row) + " |")
        self.lines.append("")
        names = ", ".join(f"`{s}`" for s in sources)
        self.add(f"Source: {names}.")

    def text(self):
        return "\n".join(self.lines).rstrip() + "\n"


# ---- Solver validation (docs/paper.md section 8) ----

def validation_cases():
    """Every case of every committed `driver validate` folder, with the folder it came from."""
    cases = []
    for path in sorted(DATA.glob("validation/*/validation.json")):
        folder = path.parent
        for case in read_json(path)["cases"]:
            config = read_json(folder / case["name"] / "perceptfoam.json")
            config = config.get("config", config)
            if (folder / "PROBE.md").exists():
                # A hand-made probe: its config does not record what was changed by hand.
                scheme = "see PROBE.md"
            else:
                # Folders written before the field existed ran the template's Euler.
                scheme = config["solver"].get("ddtScheme", "Euler")
            cases.append({**case, "folder": folder, "source": path, "scheme": scheme})
    return sorted(cases, key=lambda c: (c["cells"], c["duration"], c["folder"].name))


def quantity_cell(q):
    if q["measured"] is None:
        return "-"
    if q["relativeError"] is None:
        return f"{q['measured']:.4f}"
    return f"{q['measured']:.4f} ({pct(q['relativeError'])})"


def met_cell(case):
    judged = [q for q in case["quantities"] if q["meetsTarget"] is not None]
    met = [q["name"] for q in judged if q["meetsTarget"]]
    missed = [q["name"] for q in judged if not q["meetsTarget"]]
    if not judged:
        return "-"
    if not missed:
        return "all"
    return ("met: " + ", ".join(met) + "; " if met else "") + "missed: " + ", ".join(missed)


def run_cell(case):
    return f"{case['duration']:g} ({case['statistics']['transient']:g})"


def validation_section(page):
    cases = validation_cases()
    fixed = [c for c in cases if c["name"].startswith("cylinder")]
    oscillating = [c for c in cases if c["name"] == "oscillating"]
    sources = sorted({rel(c["source"]) for c in fixed + oscillating})

    page.add(f"## Solver validation ({paper_ref(8)})",
             "The paper's Appendix A on our case template, made by `driver validate` "
             "([validation.md](validation.md) says how the quantities are estimated). Values "
             "in brackets are relative to the paper; the targets are the bands below. Run = "
             "simulated units (the transient discarded before averaging).")

    # The targets, as the driver wrote them into the tables.
    targets, seen = [], set()
    for c in cases:
        for q in c["quantities"]:
            key = (c["name"], q["name"])
            if q["paper"] is not None and key not in seen:
                seen.add(key)
                targets.append((c["name"], q["name"], f"{q['paper']:g}", q["literature"] or "-",
                                f"+-{100 * q['tolerance']:g}%"))
    page.add("### Targets")
    page.table(["case", "quantity", "paper", "literature", "band"],
               sorted(targets), sources)

    page.add("### Single fixed cylinder")
    rows = []
    for c in fixed:
        q = {x["name"]: x for x in c["quantities"]}
        rows.append([rel(c["folder"]), c["name"], c["preset"], f"{c['cells']:,}",
                     f"{c['deltaT']:.6g}", c["scheme"], run_cell(c),
                     c["statistics"]["periods"], quantity_cell(q["mean Cd"]),
                     quantity_cell(q["Cl amplitude"]), quantity_cell(q["St"]), met_cell(c)])
    page.table(["folder", "case", "preset", "cells", "dt", "time scheme", "run (transient)",
                "periods", "mean Cd", "Cl amplitude", "St", "targets"],
               rows, sorted({rel(c["source"]) for c in fixed}))
    sentences = []
    for name in sorted({c["name"] for c in fixed}):
        runs = [c for c in fixed if c["name"] == name]
        all_met = [c["preset"] for c in runs if met_cell(c) == "all"]
        some_missed = [c["preset"] for c in runs if "missed" in met_cell(c)]
        parts = []
        if all_met:
            parts.append("meets every target on " + ", ".join(all_met))
        if some_missed:
            parts.append("misses some on " + ", ".join(some_missed))
        sentences.append(f"`{name}` " + " and ".join(parts) + ".")
    page.add(" ".join(sentences))

    page.add("### In-line oscillating cylinder",
             "x = A sin(2 pi f t) with A and f from each case's validation.json; f is twice a "
             "fixed cylinder's measured shedding frequency (the run's own preset's, or the one "
             "passed with `--oscillation-frequency`).")
    rows = []
    for c in oscillating:
        q = {x["name"]: x for x in c["quantities"]}
        rows.append([rel(c["folder"]), c["preset"], f"{c['cells']:,}", f"{c['deltaT']:.6g}",
                     c["scheme"], f"{c['extra']['frequency']:.4f}", f"{c['extra']['amplitude']:g}",
                     run_cell(c), c["statistics"]["periods"], quantity_cell(q["mean Cd"]),
                     quantity_cell(q["Cl amplitude"]), f"{q['St (lift)']['measured']:.4f}",
                     met_cell(c)])
    page.table(["folder", "preset", "cells", "dt", "time scheme", "f", "A", "run (transient)",
                "periods", "mean Cd", "Cl amplitude", "lift St", "targets"],
               rows, sorted({rel(c["source"]) for c in oscillating}))

    def cd_of(c):
        return next(q for q in c["quantities"] if q["name"] == "mean Cd")

    inside = [rel(c["folder"]) for c in oscillating if cd_of(c)["meetsTarget"]]
    outside = [c for c in oscillating if not cd_of(c)["meetsTarget"]]
    closest = max(outside, key=lambda c: cd_of(c)["relativeError"]) if outside else None
    sentence = ("Mean Cd inside its band: " + (", ".join(inside) or "none") + ".")
    if closest:
        side = "below" if all(cd_of(c)["relativeError"] < 0 for c in outside) else "outside"
        sentence += (f" Every other run is {side} it, the closest {rel(closest['folder'])} at "
                     f"{pct(cd_of(closest)['relativeError'])}.")
    # Runs that differ only in the time scheme: the same preset, f, dt and length.
    for a in oscillating:
        for b in oscillating:
            same = all(a[k] == b[k] for k in ("preset", "deltaT", "duration")) and \
                a["extra"]["frequency"] == b["extra"]["frequency"]
            if same and a["scheme"] == "Euler" and b["scheme"] == "backward":
                change = cd_of(b)["measured"] / cd_of(a)["measured"] - 1
                sentence += (f" On {a['preset']} the second-order `backward` scheme "
                             f"({rel(b['folder'])}) gives {pct(change, 2)} in mean Cd over "
                             f"Euler ({rel(a['folder'])}).")
    page.add(sentence)
    for c in oscillating:
        probe = c["folder"] / "PROBE.md"
        if probe.exists():
            title = probe.read_text().splitlines()[0].lstrip("# ").strip()
            page.add(f"`{rel(c['folder'])}`: {title} (`{rel(probe)}`).")

    small_probes_section(page)
    convergence_section(page)


def small_probes_section(page):
    """The small-mesh probes' table, as written in their README (driver wake-stats output)."""
    readme = DATA / "validation" / "small-osc-probes" / "README.md"
    if not readme.exists():
        return
    rows = [line for line in readme.read_text().splitlines() if line.startswith("|")]
    header = [cell.strip() for cell in rows[0].strip("|").split("|")]
    wanted = ["variant", "ddtScheme", "nOuterCorrectors", "mean Cd", "vs euler-n1",
              "Cl amplitude"]
    missing = [w for w in wanted if w not in header]
    if missing:
        sys.exit(f"{rel(readme)}: its table lacks the columns {missing}")
    columns = [header.index(w) for w in wanted]
    body = []
    for line in rows[2:]:
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        body.append([cells[i] for i in columns])
    page.add("### Time scheme and outer correctors on the small mesh",
             "The small oscillating case run 100 units with each combination of "
             "`solver.ddtScheme` and `solver.nOuterCorrectors`; statistics by `driver "
             "wake-stats --from 50`, as tabulated in the folder's README.")
    page.table(wanted, body, [rel(readme)])


def convergence_section(page):
    path = DATA / "validation" / "convergence" / "validation.json"
    if not path.exists():
        return
    suite = read_json(path)
    page.add("### Mesh convergence: two fixed cylinders",
             "Both cylinders fixed on the centreline, the agent's forces, on two presets.")
    rows = []
    for c in suite["cases"]:
        q = {x["name"]: x["measured"] for x in c["quantities"]}
        rows.append([c["name"], c["preset"], f"{c['cells']:,}", f"{c['deltaT']:.6g}",
                     run_cell(c), c["statistics"]["periods"], f"{q['mean Cd']:.4f}",
                     f"{q['Cl amplitude']:.4f}", f"{q['St']:.4f}"])
    conv = suite["convergence"]
    rows.append([f"{conv['coarsePreset']} vs {conv['finePreset']}", "", "", "", "", "",
                 pct(conv["relativeDifferenceCd"]), pct(conv["relativeDifferenceCl"]), ""])
    page.table(["case", "preset", "cells", "dt", "run (transient)", "periods", "agent mean Cd",
                "agent Cl amplitude", "St"], rows, [rel(path)])

    # How settled the runs are: the plain mean of the agent's Cd over consecutive windows.
    window = 20.0
    means = {}
    for c in suite["cases"]:
        with h5py.File(path.parent / c["name"] / "samples.h5", "r") as f:
            t, cd = f["time"][:], f["agent_cd"][:]
        starts = np.arange(window, t[-1] - window + 1e-9, window)
        means[c["preset"]] = [(s, s + window, cd[(t > s) & (t <= s + window)].mean())
                              for s in starts]
    header = ["window"] + list(means)
    first = next(iter(means.values()))
    rows = [[f"{s:g}-{e:g}"] + [f"{means[p][i][2]:.4f}" for p in means]
            for i, (s, e, _) in enumerate(first)]
    page.table(header, rows, [rel(path.parent / c["name"] / "samples.h5")
                              for c in suite["cases"]])
    fine, coarse = conv["finePreset"], conv["coarsePreset"]
    drift = means[fine][-1][2] / means[fine][-2][2] - 1
    last = means[coarse][-1][2] / means[fine][-1][2] - 1
    page.add(f"(Plain mean of agent Cd over each {window:g}-unit window.) The {fine} run's mean "
             f"Cd still changes by {pct(drift)} between its last two windows, so the difference "
             f"above compares equal windows, not settled statistics; over the last window alone "
             f"{coarse} is {pct(last)} against {fine}.")


# ---- Data sets (docs/paper.md section 2) ----

def dataset_rows(folder):
    rows, sources = [], []
    for path in sorted(folder.glob("*.h5")):
        manifest = read_json(path.with_name(path.name + ".manifest.json"))
        config = manifest["config"]
        with h5py.File(path, "r") as f:
            t = f["time"][:]
            oy = f["obstacle_y"][:]
            mode = manifest["dataSet"]["obstacleMode"]
            # The seed draws the random and intermittent trajectories only.
            seed = config["obstacle"]["seed"] if mode in ("random", "intermittent") else "-"
            rows.append([rel(path), manifest["dataSet"]["name"], mode, seed,
                         f"{config['preset']} ({manifest['derived']['cells']:,} cells)",
                         f"{len(t):,}", f"{t[0]:g}-{t[-1]:g}",
                         f"{manifest['dataSet']['transientDiscarded']:g}",
                         f"{oy.min():.3f} .. {oy.max():.3f}",
                         f"{f['agent_cd'][:].mean():.3f}", f"{f['obstacle_cd'][:].mean():.3f}"])
        sources += [rel(path), rel(path.with_name(path.name + ".manifest.json"))]
    return rows, sources


def datasets_section(page):
    page.add(f"## Data sets ({paper_ref(2)})",
             "Each set is one OpenFOAM run of the two-cylinder case with the agent held on the "
             "centreline, written by `driver dataset`; the first units (the transient) are "
             "discarded.")
    header = ["file", "set", "obstacle motion", "seed", "mesh", "samples", "t kept",
              "transient discarded", "obstacle y range", "mean agent Cd", "mean obstacle Cd"]
    for folder, title in ((DATA / "reduced", "The reduced preset (`data/reduced/`)"),
                          (DATA / "paper", "The paper's preset (`data/paper/`)")):
        rows, sources = dataset_rows(folder)
        if rows:
            page.add(f"### {title}")
            page.table(header, rows, sources)
    # The paper sets begin as the reduced ones (same seeds and modes, longer runs).
    notes = []
    for path in sorted((DATA / "paper").glob("*.h5")):
        short = DATA / "reduced" / path.name
        if not short.exists():
            continue
        with h5py.File(path, "r") as long_set, h5py.File(short, "r") as short_set:
            n = len(short_set["time"])
            equal = all(np.array_equal(long_set[k][:n], short_set[k][:]) for k in short_set)
        notes.append(f"the first {n:,} samples of `{rel(path)}` "
                     f"{'equal' if equal else 'differ from'} `{rel(short)}` "
                     f"{'in every column, bit for bit' if equal else ''}".rstrip())
    # The packed cases (bin.tar.xz holds the campaign's frozen binaries, not a set).
    partial = sorted(p.name.split(".")[0] for p in (DATA / "partial" / "datasets-paper")
                     .glob("*.tar.xz") if p.name != "bin.tar.xz")
    if notes:
        page.add("Check: " + "; ".join(notes) + ".")
    if partial:
        page.add("Paper-scale sets still being made (packed cases in "
                 "`data/partial/datasets-paper/`, resumed by `tools/campaign.sh start "
                 "datasets-paper`; data/LEDGER.md): " + ", ".join(partial) + ".")


# ---- Pretraining and perception (docs/paper.md sections 4, 5) ----

def config_note(folder):
    path = folder / "config.json"
    return f"`{path.read_text().strip()}`" if path.exists() else "defaults"


def pretrain_section(page):
    early_step = 100  # how soon the pretext task is solved: the loss this early in training
    rows, sources = [], []
    for path in sorted(DATA.glob("pretrained/*/summary.json")):
        s = read_json(path)
        log = read_jsonl(path.parent / "loss.jsonl")
        early = next(line["val_loss"] for line in log if line["step"] == early_step)
        rows.append([rel(path.parent), config_note(path.parent), s["steps"], s["threads"],
                     f"{early:.3f}", f"{s['trainLoss']:.3f}", f"{s['validationLoss']:.3f}",
                     f"{s['collapse']:.2f}", f"{s['wallSeconds'] / 60:.1f} min"])
        sources += [rel(path), rel(path.parent / "loss.jsonl")]
    page.add(f"## Pretraining ({paper_ref(4)})",
             "`driver pretrain` on `data/reduced/train.h5`. The loss is -(cos1 + cos2), so -2 "
             "is a perfect prediction; the collapse signal is about 1 for latents spread over "
             "the sphere and 0 for a collapsed encoder.")
    page.table(["run", "config", "steps", "threads", f"validation loss at step {early_step}",
                "final train loss", "final validation loss", "collapse signal", "wall"],
               rows, sources)


def perception_section(page):
    paper = PAPER["perception_min_test_mse"]
    paper_ratio = paper["baseline"] / paper["pretrained"]
    page.add(f"## Obstacle perception ({paper_ref(5)})",
             "`driver perceive`: pretrained and baseline agents trained identically, 3 seeds "
             "each; the figure is the minimum over training of the mean test MSE over the four "
             "test sets (D^2), as in the paper; mean +- sample std over seeds. Ratio = baseline "
             f"/ pretrained: above 1 means pretraining helps (the paper: {paper['baseline']} / "
             f"{paper['pretrained']} = {paper_ratio:.2f}).")
    rows, sources, sentences = [], [], []
    for path in sorted(DATA.glob("perceive/*/summary.json")):
        if path.parent.name == "campaign":
            continue  # the study's summary: perception_study_section
        s = read_json(path)
        manifest = read_json(path.parent / "manifest.json")
        for agent in ("baseline", "pretrained"):
            a = s["agents"][agent]
            per_seed = ", ".join(f"{x['minTestMse']:.4f}" for x in a["seeds"])
            rows.append([rel(path.parent), agent,
                         pm(a["minTestMseMean"], a["minTestMseSpread"], 4), per_seed,
                         f"{a['minTestRmseOfMean']:.3f}", f"{a['finalTrainMseMean']:.4f}", ""])
        ratios = s["ratioPerSeed"]
        rows.append([rel(path.parent), "ratio", f"{s['ratioOfMeans']:.3f}",
                     ", ".join(f"{r:.2f}" for r in ratios), "", "", f"{paper_ratio:.2f}"])
        sources += [rel(path), rel(path.parent / "manifest.json")]
        better = sum(r > 1 for r in ratios)
        verdict = "reproduced" if s["ratioOfMeans"] >= paper_ratio else "not reproduced"
        pretrained = s["agents"]["pretrained"]
        sentences.append(
            f"{rel(path.parent)} (encoder `{manifest['pretrained']}` as its manifest names it): "
            f"pretraining "
            f"lowers the test error in {better} of {len(ratios)} seeds; the ratio of the means "
            f"is {s['ratioOfMeans']:.2f} against the paper's {paper_ratio:.2f}, so the paper's "
            f"advantage is {verdict}; "
            f"its pretrained agent's final train MSE {pretrained['finalTrainMseMean']:.4f} is "
            f"{pretrained['minTestMseMean'] / pretrained['finalTrainMseMean']:.1f}x below its "
            "minimum test MSE (it fits the one training trajectory far better than the test "
            "sets).")
    page.table(["run", "agent", "min test MSE", "per seed", "RMSE of the mean",
                "final train MSE", "paper ratio"], rows, sources)
    page.add(" ".join(sentences))


def fmt(x, digits=4):
    return "-" if x is None else f"{x:.{digits}g}"


def interval(ci):
    return "-" if ci is None else f"[{ci[0]:.2f}, {ci[1]:.2f}]"


def perception_study_section(page):
    """The paper-scale study (issue 23, docs/perception-study.md): perception_study.py analyse's
    summary, committed as data/perceive/campaign/."""
    folder = DATA / "perceive" / "campaign"
    page.add("## The perception study at the paper's data scale",
             "5,000 units of training data, four 500-unit test sets, pretraining 5 seeds x h in "
             "{1, 10}, fine-tuning 3 protocols x 3 label budgets, the endpoint the test MSE at "
             "the validation-selected step; the protocol, fixed before its runs, is "
             "[perception-study.md](perception-study.md).")
    path = folder / "summary.json"
    if not path.exists():
        page.add("No result committed yet (the campaign `perception-paper`, data/LEDGER.md).")
        return
    s = read_json(path)
    plan = s["plan"]
    rows = []
    for p in s["pretext"]:
        collapse = p.get("collapse")
        rows.append([p["horizon"], p["seed"],
                     " / ".join(f"{c:.4f}" for c in p["learned"]),
                     " / ".join(f"{c:.4f}" for c in p["persistence"]),
                     "-" if collapse is None else
                     (f"{collapse:.2f}" if collapse >= 0.01 else f"{collapse:.1g}")
                     + (" (collapsed)" if p.get("collapsed") else ""),
                     f"{p['wall_seconds'] / 60:.1f} min"])
    planned = len(plan["horizons"]) * len(plan["seeds"])
    page.add(f"Pretraining: {len(rows)} of {planned} runs. Validation cosines of the predicted "
             "latents at t+h / t+2h (1 is perfect) beside the persistence forecast's "
             "(z_{t+h} = z_t): where they are close, the pretext task needs no dynamics. The "
             "collapse signal is about 1 for latents spread over the sphere and 0 for an encoder "
             "that maps every frame to one point (below 0.01: collapsed; such a run's cosines "
             "are 1 for any forecast, persistence's too).")
    page.table(["h", "seed", "learned cosines", "persistence cosines", "collapse signal",
                "wall"], rows, [rel(path)])
    cells = s["cells"]
    several = len({c["target"] for c in cells}) > 1
    collapsed = any("excluding_collapsed" in c for c in cells)

    def excluding(c):
        ex = c.get("excluding_collapsed")
        if ex is None:
            return "(none collapsed)"
        return (f"{fmt(ex['ratio'], 3)} {interval(ex['ci95'])}, {len(ex['seeds'])} seeds")
    rows = []
    for c in cells:
        mini = c["minimum_over_training"]
        rows.append(([c["target"]] if several else []) + [
            c["horizon"], c["protocol"], f"{c['label_units']:g}",
            f"{len(c['seeds'])} of {len(plan['seeds'])}",
            fmt(float(np.mean(c["baseline_mse"]))), fmt(float(np.mean(c["pretrained_mse"]))),
            f"{c['ratio']:.3f}", interval(c["ci95"]), fmt(c["p"], 3), fmt(c.get("p_holm"), 3),
            f"{mini['ratio']:.3f}"] + ([excluding(c)] if collapsed else []))
    if not rows:
        page.add("Fine-tuning: no cell has a finished run yet.")
        return
    page.add("Fine-tuning: per cell the mean test MSE of each arm at its validation-selected step "
             "(D^2), the ratio baseline / pretrained (exp of the mean per-seed log ratio; above "
             "1 pretraining helps) with its 95% t interval, the paired t test, Holm's adjustment "
             f"over the cells, and the ratio of the paper's minimum over training (the paper: "
             f"{s['paper_ratio']:.2f}).")
    page.table((["target"] if several else []) + [
        "h", "protocol", "label units", "seeds", "baseline MSE", "pretrained MSE", "ratio",
        "95% CI", "p (t)", "p (Holm)", "ratio of minima"]
        + (["ratio without collapsed encoders"] if collapsed else []), rows, [rel(path)])
    per_test_table(page, s, path, several)
    cost = s.get("cost")
    if cost:
        pre = cost["pretrain"]
        parts = [f"pretraining {pre['runs']} runs, {pre['core_hours']:.1f} core-hours"
                 + (f" ({pre['minutes_per_run']:.1f} min a run)" if pre["runs"] else "")]
        parts += [(f"{c['target']} " if several else "")
                  + f"{c['protocol']} at {c['label_units']:g} units {c['runs']} runs, "
                  f"{c['minutes_per_run']:.0f} min a run" for c in cost["perceive"]]
        page.add(f"Cost of the finished runs, each on one core: {'; '.join(parts)}; "
                 f"{cost['core_hours']:.1f} core-hours in all (a fine-tuning run trains every "
                 "arm: the pretrained agent of each h and the baseline).")
    if not s["complete"]:
        page.add("The study is not finished: the verdict by the protocol's rule (Holm p < 0.05) "
                 "waits for every seed of every cell; the cells above are partial.")
        return
    helps = [c for c in cells if c.get("p_holm", 1) < 0.05 and c["ratio"] > 1]
    hurts = [c for c in cells if c.get("p_holm", 1) < 0.05 and c["ratio"] < 1]

    def names(cs):
        return ", ".join(f"h {c['horizon']} {c['protocol']} {c['label_units']:g}" for c in cs)
    page.add(f"By the protocol's rule pretraining helps in {len(helps)} of {len(cells)} cells"
             + (f" ({names(helps)})" if helps else "") + f" and hurts in {len(hurts)}"
             + (f" ({names(hurts)})" if hurts else "") + ".")
    for png, what in (("ratio_vs_budget.png", "ratio against label budget"),
                      ("loss_curves.png", "loss curves, full fine-tuning at 5,000 units"),
                      ("trajectories.png", "inferred and real obstacle y, seed 1")):
        if (folder / png).exists():
            page.add(f"![{what}](../{rel(folder / png)})")


def per_test_table(page, s, path, several):
    """Each test set alone (descriptive, no test): where the ratio comes from, and whether either
    arm beats a predictor that ignores the taps."""
    cells = [c for c in s["cells"] if "per_test" in c]
    if not cells:
        return
    tests = list(cells[0]["per_test"])
    rows = [([c["target"]] if several else []) + [c["horizon"], c["protocol"],
                                                    f"{c['label_units']:g}"]
            + [f"{fmt(t['baseline_mse'], 2)} / {fmt(t['pretrained_mse'], 2)} ({t['ratio']:.2f})"
               for t in (c["per_test"][n] for n in tests)] for c in cells]
    page.add("Each test set alone (descriptive, no test; the endpoint is their mean): baseline / "
             "pretrained mean MSE over the seeds at the selected step (ratio: exp of the mean "
             "per-seed log ratio, as the endpoint's). test1: the obstacle on a random chain, "
             "test2: the same with a 5-unit hold after each move, test3: a sinusoid on one side, "
             "test4: the obstacle at rest on the centreline (SPEC section 2).")
    page.table((["target"] if several else []) + ["h", "protocol", "label units"] + tests,
               rows, [rel(path)])
    constant = {}
    for c in cells:
        key = (c["target"], c["label_units"])
        if key not in constant and all(t["constant_mse"] is not None
                                       for t in c["per_test"].values()):
            constant[key] = [c["per_test"][n]["constant_mse"] for n in tests]
    if constant:
        page.add("The reference that ignores the taps: always answer the mean label of the "
                 "labelled span's training part. Its MSE on each test set (a learned perception "
                 "is worth something on a test only where it is below this):")
        page.table((["target"] if several else []) + ["label units"] + tests,
                   [([k[0]] if several else []) + [f"{k[1]:g}"] + [fmt(x, 2) for x in v]
                    for k, v in constant.items()], [rel(path)])


def rl_campaign_section(page):
    """Issue 22's campaign (rl_campaign.py's summary, committed as data/rl/campaign/)."""
    rl_campaign_table(
        page, DATA / "rl" / "campaign" / "summary.json", "rl-paperSmall",
        "## The drag-reduction campaign at the paper's budget",
        "`driver rl --preset paperSmall`: pretrained and baseline x 5 seeds x 100 episodes x "
        "10 actions with the stationary and random references over the same developed flow "
        "(150 units); the endpoint is each run's time-weighted mean Cd over episodes "
        "81-100, fixed before the runs ([rl.md](rl.md)).")


def rl_lift_section(page):
    """Issue 26's second RL task (rl_campaign.py's summary, committed as data/rl/lift/)."""
    rl_campaign_table(
        page, DATA / "rl" / "lift" / "summary.json", "rl-lift-paperSmall",
        "## A second RL task: lift-fluctuation reduction",
        "`driver rl --preset paperSmall` with `reward lift_fluctuation`: pretrained and "
        "baseline x 3 seeds x 50 episodes x 10 actions from the same developed flow; the "
        "endpoint is each run's time-weighted std of the agent's Cl over episodes 41-50, the "
        "references are rl-paperSmall's stationary and random runs over the same episodes, "
        "re-scored; fixed before the runs ([rl.md](rl.md), \"A second task\").")


def rl_campaign_table(page, path, campaign, title, intro):
    """An rl campaign's runs, learning health, references and tests (rl_campaign.py's summary)."""
    page.add(title, intro)
    if not path.exists():
        page.add(f"No result committed yet (the campaign `{campaign}`, data/LEDGER.md).")
        return
    s = read_json(path)
    metric = s["endpoint"]["metric"]
    # Where each run ended up moving (descriptive): a learner that learned to hold the
    # centreline reads near 0, like the stationary reference.
    rows = [[r["encoder"], r["seed"], r["episodes"], fmt(r[f"endpoint_{metric}"]),
             fmt(r.get("mean_abs_target_y"), 3)] for r in s["runs"]]
    page.table(["encoder", "seed", "episodes", f"endpoint ({metric})",
                "mean abs y' of the moves (D, descriptive)"], rows, [rel(path)])
    # How each learner's updates went (descriptive): a critic that gives every state the same
    # value leaves the policy a state-blind baseline, which a reader of the endpoints should know.
    health = [(r, r["learning"]) for r in s["runs"] if r.get("learning")]
    if health:
        page.add("How the learners' updates went (descriptive, not an endpoint): the updates "
                 "whose critic gave every state of the episode the same value (explained "
                 "variance 0 to rounding: its perception no longer responds to the taps, and the "
                 "advantages are the returns less a constant), and the medians over all updates.")
        page.table(["encoder", "seed", "updates", "constant critic (from episode)",
                    "approx KL", "clip fraction", "explained variance", "abs adv-step corr"],
                   [[r["encoder"], r["seed"], h["updates"],
                     f"{h['constant_value_updates']}"
                     + (f" (every one from {h['constant_value_from_episode']})"
                        if h["constant_value_from_episode"] else ""),
                     fmt(h["median_approx_kl"]), fmt(h["median_clip_fraction"], 3),
                     fmt(h["median_explained_variance"], 3),
                     fmt(h["median_abs_advantage_step_correlation"], 3)] for r, h in health],
                   [rel(path)])
    refs = s["references"]
    # An exact test's p cannot go below p_min (2/32 for a sign-flip of 5 runs): say so beside it,
    # with the difference's interval where the summary has one.
    tests = ", ".join(
        f"{name} p = {fmt(t['p'], 3)} (smallest possible {fmt(t.get('p_min'), 3)}"
        + (f"; difference {fmt(t['difference'])} [{fmt(t['ci95'][0])}, {fmt(t['ci95'][1])}]"
           if t.get("ci95") else "") + ")"
        for name, t in s["tests"].items())
    page.add(f"References: stationary {fmt(refs[f'stationary_{metric}'])}, random "
             f"{fmt(refs[f'random_{metric}'])}. Exact tests: {tests or 'none yet'}.")
    # The learners' windows fall at other flow times than the references': how much the held
    # agent's level moves with the flow time bounds what that can change.
    for d in refs.get("stationary_drift", []):
        if d.get("early") is not None:
            page.add(f"The stationary run (seed {d['seed']}) over episodes "
                     f"{d['early_episodes'][0]}-{d['early_episodes'][1]} (t "
                     f"{d['early_t'][0]:g}-{d['early_t'][1]:g}): {fmt(d['early'])}; over "
                     f"{d['late_episodes'][0]}-{d['late_episodes'][1]} (t "
                     f"{d['late_t'][0]:g}-{d['late_t'][1]:g}): {fmt(d['late'])}, a drift of "
                     f"{fmt(d['difference'])} with the flow time.")
    per_action = s.get("per_action")
    if per_action and per_action["arms"]:
        arms = ", ".join(f"{e} {fmt(v)}" for e, v in sorted(per_action["arms"].items()))
        page.add(f"Also the {per_action['definition']}: {arms}; pretrained "
                 f"vs baseline p = {fmt(per_action['pretrained_vs_baseline_p'], 3)}.")
    for name, caption in (("campaign.png", "mean +- std per encoder against episode"),
                          ("trajectories.png", "the agent's y and Cd over the first and last "
                                               "episode (first seed of each learner)"),
                          ("snapshots.png", "vorticity and surface pressure early and late in "
                                            "training (first seed of each learner)")):
        figure = path.parent / name
        if figure.exists():
            page.add(f"![{caption}](../{rel(figure)})")


def rl_gap_section(page):
    """Diagnostics of the learners' gap to the held agent (tools/rl_gap.py's data/rl/campaign/gap/;
    descriptive, made after the endpoints were read)."""
    path = DATA / "rl" / "campaign" / "gap" / "summary.json"
    if not path.exists():
        return
    page.add("### Why the learners that hold the centreline end above the held agent",
             "Diagnostics on the real solver, made after the endpoints were read (descriptive, one "
             "run each; [rl.md](rl.md#the-gap-to-stationary)): the stationary arm from where a "
             "learner stopped (`hold`), and state-blind random moves of at most posMax D "
             "(`jitter`).")
    rows = [[d["name"], d["encoder"], f"{d['t_start']:g}-{d['t_end']:g}", fmt(d["mean_cd"]),
             fmt(d["mean_abs_target_y"], 3), f"{fmt(d['stationary_cd'])} ({d['stationary_over']})",
             f"{d['difference']:+.4f}", " ".join(f"{e['mean_cd']:.3f}" for e in d["episodes"])]
            for d in read_json(path)["diagnostics"]]
    page.table(["run", "arm", "flow times", "mean Cd", "mean abs y' (D)", "stationary",
                "difference", "per episode"], rows, [rel(path)])


def rl_medium_section(page):
    """Issue 22 item 7: the small mesh's references against the medium mesh's
    (tools/rl_calibration.py's data/rl/medium/)."""
    path = DATA / "rl" / "medium" / "summary.json"
    if not path.exists():
        return
    s = read_json(path)
    page.add("### The medium mesh's calibration of the references",
             "The references on the medium mesh against the small mesh's runs of the same arm and "
             "seed over the same episodes: the same moves at the same flow times "
             "([rl.md](rl.md#the-medium-meshs-calibration)). The reading, fixed before: the small "
             "mesh's levels stand for the medium's within 5% if both ratios lie in [0.95, 1.05].")
    rows = []
    for r in s["references"]:
        d = r["cd"]["paired_difference"]
        rows.append([r["arm"], r["episodes"], f"{r['t'][0]:g}-{r['t'][1]:g}",
                     "yes" if r["same_moves"] else "no", fmt(r["cd"]["medium"]),
                     fmt(r["cd"]["small"]), fmt(r["cd"]["ratio"], 3),
                     f"{d['mean']:+.4f}" + ("" if d["ci95"] is None else
                                            f" [{d['ci95'][0]:+.4f}, {d['ci95'][1]:+.4f}]"),
                     f"{fmt(r['pressure']['medium'])} / {fmt(r['pressure']['small'])}"])
    page.table(["arm", "episodes", "flow times", "same moves", "Cd medium", "Cd small", "ratio",
                "paired difference per episode (descriptive)", "pressure Cd medium / small"],
               rows, [rel(path)])
    meshes = ", ".join(f"{mesh} {fmt(m['stationary_over_random'], 3)}"
                       for mesh, m in s["meshes"].items())
    page.add(f"Stationary / random: {meshes} (the paper: 0.37 / 0.57 = 0.65). Within 5%: "
             f"{'yes' if s['within_5_percent'] else 'no'}.")
    figure = path.parent / "calibration.png"
    if figure.exists():
        page.add(f"![each episode's mean Cd on both meshes](../{rel(figure)})")


def tasks_section(page):
    """Issue 26: one perception, many tasks (tasks_summary.py's file, data/tasks/summary.json)."""
    path = DATA / "tasks" / "summary.json"
    page.add("## One perception, many tasks",
             "Pretrained against baseline on other perception targets (the paper's protocol: "
             "full fine-tuning, 5,000 label units, 5 seeds) and on a second RL task "
             "(lift-fluctuation reduction, 3 seeds per encoder, 50 episodes x 10 actions); ratio "
             "= baseline / pretrained of the task's error or cost, above 1 pretraining helps "
             "([perception-study.md](perception-study.md), [rl.md](rl.md)).")
    if not path.exists():
        page.add("No result committed yet (the campaigns `tasks-paper` and `rl-lift-paperSmall`, "
                 "data/LEDGER.md).")
        return
    s = read_json(path)
    rows = [[t["name"], t["kind"], t["metric"], fmt(t["pretrained"]), fmt(t["baseline"]),
             fmt(t["ratio"], 3), interval(t["ci95"]), fmt(t["p"], 3), len(t["seeds"])]
            for t in s["tasks"]]
    page.table(["task", "kind", "metric", "pretrained", "baseline", "ratio", "95% CI", "p",
                "seeds"], rows, [rel(path)] + sorted({t["source"] for t in s["tasks"]}))
    if not any(t["kind"] == "perception" for t in s["tasks"]):
        page.add("The perception targets are not in yet (the campaign `tasks-paper`, "
                 "data/LEDGER.md).")
    elif not s["complete"]:
        page.add("Not every task has all its seeds yet: the rows above are partial.")


# ---- Drag reduction by PPO (docs/paper.md section 6) ----

def rl_section(page):
    folder = DATA / "rl" / "reduced"
    summary_path = folder / "summary.json"
    if not summary_path.exists():
        return
    summary = current_keys(read_json(summary_path))
    runs = sorted((run for e in summary["encoders"].values() for run in e["runs"]),
                  key=lambda r: r["dir"])
    logs = {r["dir"]: read_jsonl(folder / r["dir"] / "log.jsonl") for r in runs}
    # "The first / last K episodes": a fifth of the longest run, as tools/rl_table.py does.
    k = max(1, max(len(r["meanCd"]) for r in runs) // 5)

    def stray(lines):
        return np.mean([abs(a["y_target"]) for line in lines for a in line["actions"]])

    rows, per_run = [], {}
    for r in runs:
        cd, lines = r["meanCd"], logs[r["dir"]]
        share = sum(x.get("learner_s", 0.0) for x in lines) / sum(x["wall_s"] for x in lines)
        per_run[r["dir"]] = {"encoder": lines[0]["encoder"], "first": np.mean(cd[:k]),
                             "last": np.mean(cd[-k:]), "all": np.mean(cd),
                             "closer": stray(lines[-k:]) < stray(lines[:k])}
        rows.append([r["dir"], len(cd), f"{np.mean(cd[:k]):.3f}", f"{np.mean(cd[-k:]):.3f}",
                     f"{np.mean(cd):.3f}", f"{min(cd):.3f}", f"{stray(lines[:k]):.2f}",
                     f"{stray(lines[-k:]):.2f}", f"{100 * share:.2f}%"])
    sources = [rel(summary_path), rel(folder) + "/*/log.jsonl"]

    # The stationary reference: the agent held on the centreline behind the fixed obstacle.
    test4 = DATA / "reduced" / "test4.h5"
    with h5py.File(test4, "r") as f:
        stationary = float(f["agent_cd"][:].mean())

    config = read_json(folder / runs[0]["dir"] / "manifest.json")["config"]
    page.add(f"## Drag reduction by PPO ({paper_ref(6)})",
             f"`driver rl --preset reduced` on the real solver: {config['episodes']} episodes x "
             f"{config['actionsPerEpisode']} actions on the {config['mesh']} mesh (the random "
             "reference partly 10 episodes); mean agent Cd per episode, averaged over the "
             f"first / last {k} episodes and all of them; abs y' = mean |y_target| of the moves "
             "(how far from the centreline the agent goes); learner share = network passes and "
             "PPO updates over the episode's wall time.")
    page.table(["run", "episodes", f"Cd first {k}", f"Cd last {k}", "Cd all", "Cd min",
                f"abs y' first {k}", f"abs y' last {k}", "learner share"], rows, sources)

    encoders = sorted({v["encoder"] for v in per_run.values()})
    by_encoder = {e: [v for v in per_run.values() if v["encoder"] == e] for e in encoders}
    rows = [[e, len(v)] + [pm(*mean_std(x[key] for x in v)) for key in ("first", "last", "all")]
            for e, v in by_encoder.items()]
    rows.append([f"stationary (agent on the centreline, {rel(test4)})", "", "", "",
                 f"{stationary:.3f}"])
    page.table(["encoder", "runs", f"Cd first {k}", f"Cd last {k}", "Cd all"], rows,
               sources + [rel(test4)])

    # The landscape the agents learn on: each move's drag against how far it goes.
    moves = [(abs(a["y_target"]), -reward) for lines in logs.values() for line in lines
             for a, reward in zip(line["actions"], line["rewards"])]
    edges = np.linspace(0.0, 1.0, 6)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        cds = [cd for y, cd in moves if lo <= y < hi or (hi == 1.0 and y == 1.0)]
        rows.append([f"{lo:.1f} - {hi:.1f}", len(cds), f"{np.mean(cds):.3f}" if cds else "-"])
    page.table(["abs y' of the move", "moves", "mean Cd over the move"], rows,
               [rel(folder) + "/*/log.jsonl"])

    # What the numbers say, computed.
    learners = [e for e in encoders if e not in ("random", "stationary")]
    last = {e: [x["last"] for x in by_encoder[e]] for e in encoders}
    lowest_run = min((d for d, v in per_run.items() if v["encoder"] in learners),
                     key=lambda d: per_run[d]["last"])
    lowest = per_run[lowest_run]["last"]
    learner_runs = [v for v in per_run.values() if v["encoder"] in learners]
    sentences = [
        f"{sum(v['closer'] for v in learner_runs)} of {len(learner_runs)} learner runs move "
        f"nearer the centreline (the obstacle's shielding wake) in their last {k} episodes "
        f"than in their first {k}.",
        f"Random motion costs Cd {pm(*mean_std(x['all'] for x in by_encoder['random']))} "
        f"(all episodes, mean over its runs), against the paper's about "
        f"{PAPER['rl_random_cd']}.",
        ("No learner beats the agent held on the centreline: the lowest last-"
         f"{k} mean of any learner run is {lowest:.3f} ({lowest_run}), above {stationary:.3f}."
         if lowest > stationary else
         f"The learner run {lowest_run} ends ({lowest:.3f}) below the agent held on the "
         f"centreline ({stationary:.3f})."),
    ]
    for e in learners:
        t = stats.ttest_ind(last[e], last["random"], equal_var=False)
        sentences.append(f"Over the last {k} episodes {e} vs random: Welch t = "
                         f"{t.statistic:.2f}, p = {t.pvalue:.2f}.")
    if len(learners) == 2:
        t = stats.ttest_ind(last[learners[0]], last[learners[1]], equal_var=False)
        sentences.append(f"{learners[0]} vs {learners[1]}: t = {t.statistic:.2f}, "
                         f"p = {t.pvalue:.2f}.")
    best = min(mean_std(last[e])[0] for e in learners)
    target = PAPER["rl_pretrained_cd_after_100_episodes"]
    sentences.append(f"The paper's pretrained agent ends below {target}; the best learner mean "
                     f"here is {best:.3f}, so that result is "
                     f"{'reproduced' if best < target else 'not reproduced'}.")
    page.add(" ".join(sentences))

    # How these runs differ from the current code (docs/rl.md): read from their manifests and logs.
    pos_max = config["posMax"]
    actions = [a for lines in logs.values() for line in lines for a in line["actions"]]
    monotone = sum(abs(abs(a["y_target"]) - pos_max * (a["a_pos"] + 1) / 2) < 1e-9
                   for a in actions)
    centring = ("no `centreRewards` field (made before reward centring)"
                if "centreRewards" not in config else f"centreRewards {config['centreRewards']}")
    page.add(f"How these runs were made (their manifests and logs): policyLr "
             f"{config['policyLr']:g}, valueLr {config['valueLr']:g}, {centring}; {monotone} of "
             f"{len(actions)} moves follow the current action mapping |y'| = posMax (a_pos + 1) "
             f"/ 2 ({paper_ref(6)}). So they measure an earlier learner; "
             "[rl.md](rl.md) has the checks of the current one on a known answer.")


# ---- Sensitivity maps (docs/paper.md section 7) ----

def sensitivity_section(page):
    path = ROOT / "docs" / "figures" / "sensitivity-reduced" / "sensitivity.csv"
    if not path.exists():
        return
    with open(path) as f:
        table = list(csv.reader(f))
    body = table[1:]
    # The labels hold ", " and the writer does not quote them: a fragment that starts with a
    # space continues the label before it.
    header = []
    for fragment in table[0]:
        if fragment.startswith(" ") and header:
            header[-1] += "," + fragment
        else:
            header.append(fragment)
    if len(header) != len(body[0]):
        sys.exit(f"{rel(path)}: {len(header)} labels in the header, {len(body[0])} columns")
    angle = np.array([float(row[header.index("theta_deg")]) for row in body])
    from_front = np.minimum(angle, 360.0 - angle)  # degrees from the upstream stagnation point
    sectors = [("front (0-45)", 0, 45), ("shoulders (45-135)", 45, 135),
               ("rear (135-180)", 135, 181)]
    rows = []
    for column, model in enumerate(header):
        if model in ("tap", "theta_deg"):
            continue
        s = np.array([float(row[column]) for row in body])
        shares = [s[(from_front >= lo) & (from_front < hi)].sum() / s.sum()
                  for _, lo, hi in sectors]
        rows.append([model] + [f"{100 * x:.0f}%" for x in shares]
                    + [f"{angle[int(np.argmax(s))]:g}"])
    page.add(f"## Sensitivity maps ({paper_ref(7)})",
             "Share of each encoder's summed sensitivity S_i by sector of the cylinder, in "
             "degrees from the upstream stagnation point (tap 0), and the angle of its largest "
             "S_i; the six encoders of the paper's figure, from the reduced runs "
             "([figure](figures/sensitivity-reduced/sensitivity.png)).")
    page.table(["model"] + [name for name, _, _ in sectors] + ["peak at (deg)"], rows,
               [rel(path)])


# ---- Solver cost ----

def cost_section(page):
    cases = validation_cases()
    groups = {}
    for c in cases:
        body = "two cylinders" if c["name"].startswith("convergence") else "one cylinder"
        groups.setdefault((c["cells"], c["preset"], body, f"{c['deltaT']:.6g}"), []).append(
            c["wallSecondsPerUnit"])
    def span(v):
        return f"{min(v):.0f}" if round(min(v)) == round(max(v)) else f"{min(v):.0f} - {max(v):.0f}"

    rows = [[preset, body, f"{cells:,}", dt, len(v), span(v)]
            for (cells, preset, body, dt), v in sorted(groups.items())]
    page.add("## Solver cost",
             "Solver wall seconds per simulated unit of the validation runs (serial, all runs "
             "of a case, from its progress.jsonl), as recorded: most ran beside other solvers, "
             "so these are upper bounds. The controlled benchmark per preset and overset method "
             "is [solver-cost.md](solver-cost.md).")
    page.table(["preset", "geometry", "cells", "dt", "cases", "wall s per unit"], rows,
               sorted({rel(c["source"]) for c in cases}))


def make_page():
    page = Page()
    page.add("# Results",
             "<!-- Generated by tools/make_results_doc.py from the committed files under data/; "
             "do not edit by hand (ctest `tools.results_doc` fails when it is stale). -->",
             "What the committed runs measured, section by section of the paper "
             "([paper.md](paper.md) maps each section to the code). Every number is read from "
             "the file named under its table; the paper's own results are quoted beside ours. "
             "Regenerate with `/usr/bin/python3 tools/make_results_doc.py`.")
    validation_section(page)
    datasets_section(page)
    pretrain_section(page)
    perception_section(page)
    perception_study_section(page)
    rl_section(page)
    rl_campaign_section(page)
    rl_gap_section(page)
    rl_medium_section(page)
    rl_lift_section(page)
    tasks_section(page)
    sensitivity_section(page)
    cost_section(page)
    return page.text()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if the page differs from what would be written")
    parser.add_argument("--out", type=Path, default=PAGE, help="the page (docs/results.md)")
    args = parser.parse_args()
    text = make_page()
    if args.check:
        current = args.out.read_text() if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is stale: run /usr/bin/python3 tools/make_results_doc.py",
                  file=sys.stderr)
            sys.exit(1)
        print(f"{args.out} is up to date")
        return
    args.out.write_text(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
