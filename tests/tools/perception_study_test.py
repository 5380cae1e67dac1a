#!/usr/bin/env python3
"""tools/perception_study.py: the statistics on known answers, then a whole tiny study with the real
driver on committed data (plan, run, resume of one job, analyse).

    perception_study_test.py DRIVER
"""
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

root = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(root / "tools"))
import perception_study as study  # noqa: E402

failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAIL: {what}")


def near(a, b, tol=1e-4):
    return abs(a - b) <= tol * max(1.0, abs(b))


# ---- Known answers ----
# d = log ratios 0.1 .. 0.5: mean 0.3, sd 0.158114, se 0.0707107, t = 4.2426 on 4 df.
base = [math.exp(x) for x in (0.1, 0.2, 0.3, 0.4, 0.5)]
s = study.cell_statistics(base, [1.0] * 5)
check(near(s["ratio"], math.exp(0.3)), f"ratio {s['ratio']}")
check(near(s["p"], 0.013236, 1e-3), f"paired t p {s['p']} (t = 4.2426, 4 df: 0.01324)")
check(near(s["p_wilcoxon"], 2 / 32), f"Wilcoxon p {s['p_wilcoxon']} (all 5 positive: 2/32)")
half = 2.776445 * 0.158114 / math.sqrt(5)
check(near(s["ci95"][0], math.exp(0.3 - half)) and near(s["ci95"][1], math.exp(0.3 + half)),
      f"ci95 {s['ci95']}")
# No effect: a ratio of 1 and an interval across it.
s = study.cell_statistics([1.0, 2.0, 3.0], [1.1, 1.8, 3.1])
check(s["ci95"][0] < 1 < s["ci95"][1], f"no-effect interval {s['ci95']}")
check(study.holm([0.01, 0.04, 0.03]) == [0.03, 0.06, 0.06], f"holm {study.holm([0.01, 0.04, 0.03])}")
# What is left: a job is timed by the finished jobs of its kind, else of its protocol and budget
# for another target, else of its label budget.
with tempfile.TemporaryDirectory() as tmp:
    names = ["perceive full 250 units seed 1", "perceive full 250 units seed 2",
             "perceive full 250 units seed 3", "perceive probe 250 units seed 1",
             "perceive probe 1000 units seed 1", "lift: perceive full 250 units seed 1"]
    jobs = [{"name": n, "folder": Path(tmp) / str(i), "kind": "perceive",
             "config": {"labelUnits": int(n.split()[-4]),
                        "target": "lift" if n.startswith("lift") else None}}
            for i, n in enumerate(names)]
    for job, wall in ((jobs[0], 100.0), (jobs[1], 300.0)):
        job["folder"].mkdir()
        (job["folder"] / "summary.json").write_text(json.dumps({"wallSeconds": wall}))
    estimate = study.estimate_left(jobs)
    check(estimate == (4, 600.0, 2, 1), f"estimate_left {estimate}: 4 left, 200 s each for three, "
                                        "one by its budget only, one by another target's, one "
                                        "untimed")

# ---- A tiny study on committed data ----
driver = sys.argv[1]
plan = {
    "data": str(root / "data/reduced"), "train": "test1.h5", "tests": ["test2.h5", "test3.h5"],
    "horizons": [1, 3], "seeds": [1, 2],
    "pretrain": {"window": 20, "batchSize": 16, "chunks": 2, "steps": 20, "logEvery": 10,
                 "checkpointEvery": 10, "validationFraction": 0.1, "validationWindows": 64},
    "perceive": {"window": 20, "labelLag": 25, "batchSize": 16, "chunks": 2, "steps": 20,
                 "evalEvery": 5, "evalStride": 10, "trainEvalWindows": 64,
                 "validationFraction": 0.2, "seeds": 1, "checkpointEvery": 5},
    "protocols": {"full": {"trainEncoder": True}, "probe": {"trainEncoder": False}},
    "label_units": [40, 100],
    "paper_ratio": 1.61,
    "targets": {"obstacle_y": {},
                "obstacle_velocity": {"target": "obstacle_velocity", "standardiseLabels": True}},
}
with tempfile.TemporaryDirectory() as tmp:
    folder = Path(tmp) / "study"
    plan_file = Path(tmp) / "plan.json"
    plan_file.write_text(json.dumps(plan))
    tool = [sys.executable, str(root / "tools/perception_study.py")]
    run = lambda *a: subprocess.run(tool + list(a), capture_output=True, text=True)  # noqa: E731
    r = run("plan", str(folder), "--plan", str(plan_file))
    check(r.returncode == 0, f"plan: {r.stderr}")
    # Drained as soon as its first job starts: the running jobs finish, no other starts.
    drained = subprocess.Popen(tool + ["run", str(folder), "--driver", driver, "--jobs", "2"],
                               stdout=subprocess.PIPE, text=True)
    progress = folder / "progress.jsonl"
    while not (progress.exists() and '"start"' in progress.read_text()):
        time.sleep(0.02)
    (folder / "drain").touch()
    output = drained.communicate(timeout=600)[0]
    events = [json.loads(l) for l in progress.read_text().splitlines()]
    started = [e["job"] for e in events if e["event"] == "start"]
    finished = [e["job"] for e in events if e["event"] == "done"]
    check(drained.returncode == 0 and "(drained; `run` resumes)" in output, f"drain: {output}")
    check(0 < len(started) < 20 and sorted(started) == sorted(finished),
          f"drained: every started job finished and no other began ({started}, {finished})")
    r = run("run", str(folder), "--driver", driver, "--jobs", "2")
    check(r.returncode == 0 and "20/20 jobs done" in r.stdout, f"run: {r.stdout}\n{r.stderr}")
    # Resume: a lost result is made again, and nothing else.
    (folder / "perceive/obstacle_y/probe_100_seed2/summary.json").unlink()
    before = len((folder / "progress.jsonl").read_text().splitlines())
    r = run("run", str(folder), "--driver", driver)
    events = [json.loads(l) for l in (folder / "progress.jsonl").read_text().splitlines()][before:]
    check([e["job"] for e in events if e["event"] == "start"]
          == ["obstacle_y: perceive probe 100 units seed 2"],
          f"resume ran {events}")
    # A perceive job killed after its checkpoint at step 10 goes on from it with --resume.
    job = next(j for j in study.jobs_of(folder, study.load_plan(folder), root)
               if j["name"] == "obstacle_y: perceive full 40 units seed 1")
    job_folder = Path(job["folder"])
    shutil.rmtree(job_folder)
    job_folder.mkdir(parents=True)
    (job_folder / "config.json").write_text(json.dumps(job["config"]))
    killed = subprocess.run(study.command_of(job, driver) + ["--stop-after-step", "12"],
                            capture_output=True, text=True)
    check(killed.returncode == 0 and (job_folder / "checkpoint.json").exists()
          and not (job_folder / "summary.json").exists(), f"stopped job: {killed.stderr}")
    r = run("run", str(folder), "--driver", driver)
    log = (job_folder / "driver.log").read_text()
    check(r.returncode == 0 and "perceive: resuming" in log and "at seed 1 step 10" in log
          and (job_folder / "summary.json").exists()
          and not (job_folder / "checkpoint.json").exists(), f"resumed job: {r.stdout}\n{log}")
    # A changed protocol is refused in the same folder.
    plan_file.write_text(json.dumps(dict(plan, seeds=[1, 2, 3])))
    r = run("plan", str(folder), "--plan", str(plan_file))
    check(r.returncode != 0 and "another plan" in r.stderr, f"changed plan: {r.stderr}")

    out = Path(tmp) / "results"
    r = run("analyse", str(folder), "--out", str(out))
    check(r.returncode == 0, f"analyse: {r.stderr}")
    summary = json.loads((out / "summary.json").read_text())
    check(summary["complete"], "summary complete")
    cells = summary["cells"]
    check(len(cells) == 2 * 2 * 2 * 2, f"{len(cells)} cells (2 targets x 2 h x 2 protocols x 2 budgets)")
    for c in cells:
        for key in ("horizon", "protocol", "label_units", "seeds", "baseline_mse",
                    "pretrained_mse", "ratio", "ci95", "p"):
            check(key in c, f"cell field {key}")
        # The cell's numbers are the runs' own: the seed's summary, its agent, its endpoint.
        per = json.loads((folder / f"perceive/{c['target']}/{c['protocol']}_"
                          f"{c['label_units']:g}_seed1" / "summary.json").read_text())
        check(per["target"]["name"] == c["target"], "the cell's runs are of its target")
        check(c["pretrained_mse"][0] == per["agents"][f"h{c['horizon']}"]["seeds"][0]
              ["selectedTestMse"], "pretrained_mse is the selected test MSE of agent h")
        check(c["baseline_mse"][0] == per["agents"]["baseline"]["seeds"][0]["selectedTestMse"],
              "baseline_mse is the baseline's")
        check(near(c["ratio"], math.exp(sum(math.log(b / p) for b, p in
                                            zip(c["baseline_mse"], c["pretrained_mse"])) / 2)),
              "ratio is the geometric mean of the per-seed ratios")
        check("p_holm" in c and c["p_holm"] >= c["p"], "Holm-adjusted p")
        # Per test set (descriptive): the endpoint is the mean over the tests of these errors.
        tests = c["per_test"]
        check(sorted(tests) == ["test2", "test3"], f"per_test {sorted(tests)}")
        for arm in ("baseline", "pretrained"):
            check(near(sum(t[f"{arm}_mse"] for t in tests.values()) / len(tests),
                       sum(c[f"{arm}_mse"]) / len(c["seeds"])),
                  f"{arm}: the per-test errors at the selected step average to the endpoint")
        # The constant predictor: the training part's mean label, scored on each test's labels.
        folder1 = folder / f"perceive/{c['target']}/{c['protocol']}_{c['label_units']:g}_seed1"
        manifest = json.loads((folder1 / "manifest.json").read_text())
        predictions = json.loads((folder1 / "predictions.json").read_text())["tests"]
        if c["target"] == "obstacle_y":
            with h5py.File(manifest["train"]["path"]) as f:
                mean = float(np.mean(f["obstacle_y"][: manifest["train"]["labelledFrames"] -
                                                      manifest["train"]["validationFrames"]]))
            labels = {n: np.interp(t["label_time"], t["time"], t["obstacle_y"])
                      for n, t in predictions.items()}
        else:
            mean, labels = manifest["target"]["labelMean"], {
                n: np.asarray(t["label"]) for n, t in predictions.items()}
        for n, t in tests.items():
            check(near(t["constant_mse"], float(np.mean((labels[n] - mean) ** 2)), 1e-9),
                  f"{c['target']} {n}: the constant predictor's MSE {t['constant_mse']}")
    tasks = summary["tasks"]
    check(sorted(t["name"] for t in tasks) == ["obstacle_velocity (h = 1)", "obstacle_velocity (h = 3)",
                                                 "obstacle_y (h = 1)", "obstacle_y (h = 3)"],
          f"tasks {[t['name'] for t in tasks]}")
    for t in tasks:
        for key in ("name", "kind", "metric", "pretrained", "baseline", "ratio", "ci95"):
            check(key in t, f"task field {key}")
    check(len(summary["pretext"]) == 4 and all(len(p["persistence"]) == 2
                                               for p in summary["pretext"]),
          "pretext cosines beside persistence for every pretraining run")
    # The cost counts each run once: a perceive run serves every h's cell.
    walls = [json.loads(f.read_text())["wallSeconds"]
             for f in sorted(folder.glob("*/**/summary.json"))]
    cost = summary["cost"]
    check(cost["pretrain"]["runs"] == 4 and len(cost["perceive"]) == 2 * 2 * 2,
          f"cost rows {cost['pretrain']['runs']}, {len(cost['perceive'])}")
    check(sum(c["runs"] for c in cost["perceive"]) == len(walls) - 4 and
          near(cost["core_hours"] * 3600, sum(walls)), f"cost {cost['core_hours']} h of {walls} s")
    for png in ("ratio_vs_budget.png", "loss_curves.png", "trajectories.png"):
        check((out / png).exists() and (out / png).stat().st_size > 10000, png)

    check(not any(p["collapsed"] for p in summary["pretext"]) and
          not any("excluding_collapsed" in c for c in cells), "no encoder collapsed here")
    # An encoder whose collapse signal fell below 0.01 is flagged, and each cell of its h gets
    # the statistics without its seed beside the primary ones (which keep every seed).
    pre = folder / "pretrain/h3_seed2/summary.json"
    pre.write_text(json.dumps(dict(json.loads(pre.read_text()), collapse=0.001)))
    r = run("analyse", str(folder), "--out", str(Path(tmp) / "collapsed"), "--no-plot")
    flagged = json.loads((Path(tmp) / "collapsed/summary.json").read_text())
    check([(p["horizon"], p["seed"]) for p in flagged["pretext"] if p["collapsed"]] == [(3, 2)],
          "the collapsed encoder is flagged")
    for c, before in zip(flagged["cells"], cells):
        check(c["ratio"] == before["ratio"], "the primary statistics keep every seed")
        if c["horizon"] == 3:
            ex = c["excluding_collapsed"]
            check(ex["seeds"] == [1] and near(ex["ratio"], c["baseline_mse"][0] /
                                               c["pretrained_mse"][0]),
                  f"without the collapsed seed: {ex}")
        else:
            check("excluding_collapsed" not in c, "h = 1 had no collapsed encoder")

    # Issue 26's table gathers these rows with an RL task's (tools/tasks_summary.py).
    rl_summary = Path(tmp) / "rl.json"
    rl_summary.write_text(json.dumps({"task": {
        "name": "rl: lift_std", "kind": "rl", "metric": "m", "pretrained": 0.5, "baseline": 0.6,
        "ratio": 1.2, "ci95": [0.9, 1.6], "p": 0.3, "seeds": [0, 1]}}))
    r = subprocess.run([sys.executable, str(root / "tools/tasks_summary.py"), "--perception",
                        str(out / "summary.json"), "--rl", str(rl_summary), "--out",
                        str(Path(tmp) / "tasks.json")], capture_output=True, text=True)
    check(r.returncode == 0, f"tasks_summary: {r.stderr}")
    gathered = json.loads((Path(tmp) / "tasks.json").read_text())
    check([t["name"] for t in gathered["tasks"]] == [t["name"] for t in tasks] + ["rl: lift_std"]
          and all(g["ratio"] == t["ratio"] and g["seeds"] == [1, 2]
                  for g, t in zip(gathered["tasks"], tasks)),
          f"the gathered tasks are the study's rows, then the RL task: {gathered}")
    check(gathered["complete"] is False, "an RL task with 2 of 3 seeds leaves the table incomplete")
    # The RL task alone, with its 3 seeds: every seed is in, yet no perception row is.
    rl_summary.write_text(rl_summary.read_text().replace("[0, 1]", "[0, 1, 2]"))
    for sources, complete in (([], False), (["--perception", str(out / "summary.json")], True)):
        r = subprocess.run([sys.executable, str(root / "tools/tasks_summary.py"), *sources,
                            "--rl", str(rl_summary), "--out", str(Path(tmp) / "tasks.json")],
                           capture_output=True, text=True)
        gathered = json.loads((Path(tmp) / "tasks.json").read_text())
        check(r.returncode == 0 and gathered["complete"] is complete,
              f"tasks_summary {sources}: complete {gathered['complete']}, expected {complete}")

    # The RL campaign's encoder: the horizon of lowest mean validation MSE (full, 100 units,
    # the first target), then its seed of lowest validation MSE; recomputed here from the runs.
    r = run("select", str(folder), "--copy-to", str(Path(tmp) / "selected"))
    check(r.returncode == 0, f"select: {r.stderr}")
    val = {h: {k: json.loads((folder / f"perceive/obstacle_y/full_100_seed{k}/summary.json")
                             .read_text())["agents"][f"h{h}"]["seeds"][0]["selectedValidationMse"]
               for k in (1, 2)} for h in (1, 3)}
    def best(candidates):
        h = min(candidates, key=lambda h: sum(candidates[h].values()) / len(candidates[h]))
        return h, min(candidates[h], key=candidates[h].get)
    # h = 3 seed 2 was made collapsed above: no candidate, though the rule with it is reported.
    unamended = best(val)
    best_h, best_k = best({1: val[1], 3: {1: val[3][1]}})
    chosen = json.loads((Path(tmp) / "selected/selection.json").read_text())
    check((chosen["horizon"], chosen["seed"]) == (best_h, best_k),
          f"selected {chosen['horizon']}, {chosen['seed']}; expected {best_h}, {best_k} of {val}")
    check(chosen["collapsed"] == [{"horizon": 3, "seed": 2}] and
          (chosen["withCollapsed"]["horizon"], chosen["withCollapsed"]["seed"]) == unamended,
          f"the collapsed encoder left out, the choice with it reported: {chosen}")
    check((Path(tmp) / "selected/encoder.json").read_bytes() ==
          (folder / f"pretrain/h{best_h}_seed{best_k}/encoder.json").read_bytes(),
          "the selected encoder is a copy of that pretraining run's")
    # The copy for older drivers (no input tensors, the standardisation from meta) computes the
    # same as the original: driver infer over a data set gives the same numbers to the bit.
    import h5py  # noqa: E402  (Debian's python3-h5py, as the other tools)
    outputs = []
    for name, tensors in (("encoder.json", True), ("encoder-without-input-tensors.json", False)):
        weights = Path(tmp) / "selected" / name
        check(("input_mean" in json.loads(weights.read_text())) == tensors,
              f"{name}: input tensors {'expected' if tensors else 'not expected'}")
        infer = Path(tmp) / f"infer-{name}.h5"
        r = subprocess.run([driver, "infer", "--weights", str(weights), "--data",
                            str(root / "data/reduced/test2.h5"), "--out", str(infer),
                            "--window", "20", "--stride", "50"], capture_output=True, text=True)
        check(r.returncode == 0, f"infer {name}: {r.stderr}")
        with h5py.File(infer) as f:
            outputs.append({k: f[k][()] for k in f.keys() if isinstance(f[k], h5py.Dataset)})
    check("h" in outputs[0] and "z" in outputs[0] and outputs[0].keys() == outputs[1].keys() and
          all((outputs[0][k] == outputs[1][k]).all() for k in outputs[0]),
          "the copy without input tensors infers the same numbers as the original")

    # A study without every seed of the deciding cell refuses to select.
    (folder / "perceive/obstacle_y/full_100_seed2/summary.json").unlink()
    r = run("select", str(folder), "--copy-to", str(Path(tmp) / "selected2"))
    check(r.returncode != 0 and "full_100_seed2/summary.json is missing" in r.stderr,
          f"select on an incomplete study: {r.stderr}")

    # A later study on the same data takes this one's encoders instead of pretraining again.
    later = Path(tmp) / "later"
    plan_file.write_text(json.dumps(dict(plan, pretrained_from=str(folder), seeds=[1],
                                         label_units=[100], protocols={"full": {}},
                                         targets={"obstacle_cl": {"target": "obstacle_cl"}})))
    r = run("plan", str(later), "--plan", str(plan_file))
    r = run("run", str(later), "--driver", driver)
    check(r.returncode == 0 and "1/1 jobs done" in r.stdout, f"later study: {r.stdout}{r.stderr}")
    m = json.loads((later / "perceive/full_100_seed1/manifest.json").read_text())
    check(m["pretrained"]["h3"] == str(folder / "pretrain/h3_seed1/encoder.json"),
          f"the later study's encoders: {m['pretrained']}")
    check(not (later / "pretrain").exists(), "the later study pretrains nothing")

print("perception_study: " + ("ok" if not failures else f"{len(failures)} failures"))
sys.exit(1 if failures else 0)
