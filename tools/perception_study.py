#!/usr/bin/env python3
"""The perception study of issue 23: does pretraining help the obstacle-perception task, and where?

    perception_study.py plan    STUDY [--plan PLAN.json]   write STUDY/study.json (the protocol)
    perception_study.py run     STUDY --driver DRIVER [--jobs 2]
                                run (or resume) every job of the plan, `jobs` at a time
    perception_study.py status  STUDY                      jobs done, running, left
    perception_study.py analyse STUDY --out DIR            statistics, figures, DIR/summary.json
    perception_study.py select  STUDY --copy-to DIR        the encoder the RL campaign takes

The protocol is fixed in study.json before any result exists (the defaults below are the paper-scale
study; tests pass a tiny plan):
  - pretraining: for each horizon h and seed k, `driver pretrain` on the whole training set;
  - fine-tuning: for each protocol (full fine-tuning as the paper, full at a lower encoder learning
    rate, a linear probe), label budget (the first U units of the training set carry labels) and
    seed k, one `driver perceive` run with one agent per horizon ("h1", "h10": the encoders of
    pretraining seed k) and the baseline (random initialisation of seed k), all on the same
    batches. Its last `validationFraction` of the labelled span selects the reported step.
  - endpoint (primary): mean test MSE over the test sets at the step of minimum validation MSE;
    secondary: the paper's minimum over training.
  - statistics per (h, protocol, budget) cell: per seed d_k = log(baseline_k / pretrained_k);
    ratio = exp(mean d) with a 95% t interval; paired t test (= one-sample t on d) and Wilcoxon
    signed-rank (exact), two-sided; Holm's correction over the cells of the primary endpoint.
  - the RL campaign's encoder (issue 22 item 5), a rule fixed with the protocol: the paper's
    fine-tuning (protocol `full`, the largest label budget, the first target); the horizon whose
    mean validation MSE over the seeds is lowest, then that horizon's seed with the lowest
    validation MSE. Validation only: the test sets play no part in it. Collapsed encoders are no
    candidates (an amendment, docs/perception-study.md).
A plan may add "targets" (perceive config overrides per perception target, issue 26: each in
perceive/<target>/) and "pretrained_from" (another study folder whose pretrain/ encoders it uses).
A job is done when its summary.json exists; an unfinished job resumes from its checkpoint (a
perceive run without one, or from a driver before perceive had checkpoints, starts again).
SIGTERM stops the running jobs (resume with `run`: each loses what it did since its last
checkpoint); a file STUDY/drain lets them finish and starts no other.
"""
import argparse
import functools
import hashlib
import itertools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

# The paper-scale protocol (issue 23). Changing it after results exist makes another study.
DEFAULT_PLAN = {
    "data": "data/paper",                       # relative to the repository, or absolute
    "train": "train.h5",                        # 5,000 units, random obstacle motion
    "tests": ["test1.h5", "test2.h5", "test3.h5", "test4.h5"],
    "horizons": [1, 10],                        # pretext: predict z_{t+h}, z_{t+2h}
    "seeds": [1, 2, 3, 4, 5],                   # pretraining seed k pairs with fine-tuning seed k
    # The reduced study's pretraining (data/pretrained/reduced-h10) with twice the steps for five
    # times the data; 5% (the last 250 units) held out to score the pretext task and persistence.
    "pretrain": {"window": 100, "batchSize": 128, "chunks": 4, "steps": 6000,
                 "learningRate": 1e-3, "validationFraction": 0.05, "validationWindows": 1024,
                 "logEvery": 100, "checkpointEvery": 500},
    # The paper's perception task; the same step count for every budget, evaluated every 25 steps
    # (81 points) on every 10th window (one a time unit).
    "perceive": {"window": 100, "labelLag": 100, "batchSize": 64, "chunks": 8, "steps": 2000,
                 "learningRate": 1e-3, "evalEvery": 25, "evalStride": 10,
                 "trainEvalWindows": 1024, "validationFraction": 0.2, "seeds": 1},
    "protocols": {
        "full": {"trainEncoder": True},                                # the paper
        "full_lowlr": {"trainEncoder": True, "encoderLearningRate": 1e-4},
        "probe": {"trainEncoder": False},                              # encoder + GRU frozen
    },
    "label_units": [250, 1000, 5000],
    "paper_ratio": 0.0696 / 0.0432,
    # Perception targets (perceive config overrides): the paper's task only. A plan with several
    # (issue 26: velocity, lift, the agent's Cd forecast) puts each in perceive/<target>/.
    "targets": {"obstacle_y": {}},
}



def load_plan(study):
    return json.loads((Path(study) / "study.json").read_text())


def data_path(plan, name, root):
    base = Path(plan["data"])
    return str((base if base.is_absolute() else Path(root) / base) / name)


def pretrain_dir(study, h, seed, plan=None):
    """pretrain/h<h>_seed<k> of this study, or of the study the plan's "pretrained_from" names
    (a later study on the same data reuses the encoders instead of pretraining again)."""
    base = Path(study)
    if plan is not None and plan.get("pretrained_from"):
        base = Path(plan["pretrained_from"])
        if not base.is_absolute():
            base = Path(study).parent / base
    return base / "pretrain" / f"h{h}_seed{seed}"


def targets_of(plan):
    return plan.get("targets", {"obstacle_y": {}})


def perceive_dir(study, protocol, units, seed, target=None, plan=None):
    """perceive/<protocol>_<units>_seed<k>, under perceive/<target>/ when the plan has several."""
    base = Path(study) / "perceive"
    if plan is not None and len(targets_of(plan)) > 1:
        base = base / target
    return base / f"{protocol}_{units:g}_seed{seed}"


def jobs_of(study, plan, root):
    """Every job of the plan: (name, folder, needs, command builder). Pretraining comes first,
    then the runs `select` needs, then the others."""
    jobs = []
    train = data_path(plan, plan["train"], root)
    tests = [data_path(plan, t, root) for t in plan["tests"]]
    for h, seed in itertools.product(plan["horizons"], plan["seeds"]):
        if plan.get("pretrained_from"):
            break  # the encoders are another study's
        folder = pretrain_dir(study, h, seed)
        config = dict(plan["pretrain"], horizon=h, seed=seed)
        jobs.append({"name": f"pretrain h{h} seed {seed}", "folder": folder, "config": config,
                     "needs": [], "kind": "pretrain", "train": train})
    targets = targets_of(plan)
    for target, protocol, units, seed in itertools.product(targets, plan["protocols"],
                                                           plan["label_units"], plan["seeds"]):
        folder = perceive_dir(study, protocol, units, seed, target, plan)
        config = dict(plan["perceive"], **targets[target], **plan["protocols"][protocol],
                      labelUnits=units, seed=seed)
        needs = [pretrain_dir(study, h, seed, plan) for h in plan["horizons"]]
        name = f"perceive {protocol} {units:g} units seed {seed}"
        jobs.append({"name": name if len(targets) == 1 else f"{target}: {name}",
                     "folder": folder, "config": config, "needs": needs, "kind": "perceive",
                     "train": train, "tests": tests, "horizons": plan["horizons"],
                     "pretrained": [str(pretrain_dir(study, h, seed, plan) / "encoder.json")
                                    for h in plan["horizons"]],
                     "selects": (target == next(iter(targets)) and protocol == "full"
                                 and units == max(plan["label_units"]))})
    # Scheduling only (every job is independent): the cell that selects the RL campaign's
    # encoder (`select`) runs right after pretraining, so that campaign can start early.
    jobs.sort(key=lambda j: 0 if j["kind"] == "pretrain" else 1 if j["selects"] else 2)
    return jobs


def done(folder):
    return (Path(folder) / "summary.json").exists()


def command_of(job, driver):
    folder = Path(job["folder"])
    config = folder / "config.json"
    if job["kind"] == "pretrain":
        cmd = [driver, "pretrain", "--data", job["train"], "--out", str(folder), "--config",
               str(config), "--no-plot"]
        if (folder / "checkpoint.json").exists():
            cmd.append("--resume")
        return cmd
    pretrained = [f"h{h}={w}" for h, w in zip(job["horizons"], job["pretrained"])]
    cmd = [driver, "perceive", "--train", job["train"], "--test", *job["tests"], "--pretrained",
           *pretrained, "--out", str(folder), "--config", str(config), "--no-plot"]
    if (folder / "checkpoint.json").exists():
        cmd.append("--resume")
    return cmd


def start_job(job, driver):
    folder = Path(job["folder"])
    if job["kind"] == "perceive" and folder.exists() and not (folder / "checkpoint.json").exists():
        shutil.rmtree(folder)  # an unfinished perceive run without a checkpoint starts again
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps(job["config"], indent=1) + "\n")
    log = open(folder / "driver.log", "a")
    return subprocess.Popen(command_of(job, driver), stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)


def record(study, event):
    event["time"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    with open(Path(study) / "progress.jsonl", "a") as f:
        f.write(json.dumps(event) + "\n")


def run(args):
    study = Path(args.study).resolve()
    plan = load_plan(study)
    root = Path(__file__).resolve().parent.parent
    jobs = jobs_of(study, plan, root)
    running = {}  # pid -> (job, process, start)
    stopping = []

    def stop(signum, frame):
        stopping.append(signum)
        for _, process, _ in running.values():
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:  # the job ended, or `campaign.sh stop` signalled it too
                pass

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    # STUDY/drain (campaign.sh drain): start no new job, let the running ones finish, then end,
    # so that a session can end without losing the steps since their last checkpoints.
    drain = study / "drain"
    drain.unlink(missing_ok=True)
    failed = []
    while not stopping:
        pending = [j for j in jobs if not done(j["folder"]) and j["name"] not in failed
                   and all(j is not r[0] for r in running.values())]
        ready = [j for j in pending if all(done(n) for n in j["needs"]) and not drain.exists()]
        while ready and len(running) < args.jobs:
            job = ready.pop(0)
            process = start_job(job, args.driver)
            running[process.pid] = (job, process, time.time())
            record(study, {"event": "start", "job": job["name"]})
            print(f"study: started {job['name']} ({sum(done(j['folder']) for j in jobs)}"
                  f"/{len(jobs)} done)", flush=True)
        if not running:
            break
        pid, status = os.wait()
        if pid not in running:
            continue
        job, process, started = running.pop(pid)
        seconds = time.time() - started
        code = os.waitstatus_to_exitcode(status)
        if stopping:
            break
        if code == 0 and done(job["folder"]):
            if job["kind"] == "pretrain":  # encoder.json is final: the checkpoints are not needed
                for name in ("checkpoint.json", "checkpoint.prev.json"):
                    (Path(job["folder"]) / name).unlink(missing_ok=True)
            record(study, {"event": "done", "job": job["name"], "seconds": round(seconds, 1)})
            print(f"study: finished {job['name']} in {seconds / 60:.1f} min", flush=True)
        else:
            failed.append(job["name"])
            record(study, {"event": "failed", "job": job["name"], "code": code})
            print(f"study: FAILED {job['name']} (exit {code}; see {job['folder']}/driver.log)",
                  flush=True)
    for _, process, _ in running.values():
        process.wait()
    left = [j["name"] for j in jobs if not done(j["folder"])]
    print(f"study: {len(jobs) - len(left)}/{len(jobs)} jobs done"
          + (" (stopped; `run` resumes)" if stopping else "")
          + (" (drained; `run` resumes)" if drain.exists() and left else "")
          + (f"; failed: {', '.join(failed)}" if failed else ""), flush=True)
    return 1 if failed else 0


def kinds_of(job):
    """The keys a job is timed by, nearest first: its name without its seed (jobs of one kind take
    about the same time); the same without its target ("obstacle_cl: perceive full 250 units" ->
    "perceive full 250 units": a target changes the labels, not the work); its label budget (a
    fine-tuning job's time depends on it more than on the protocol)."""
    config = job["config"]
    kind = job["name"].rsplit(" seed ", 1)[0]
    return (kind, ("any target", kind.split(": ", 1)[-1]),
            (job["kind"], config.get("target"), config.get("labelUnits")))


def estimate_left(jobs):
    """(jobs left, core-seconds they should take, how many of them were timed only by finished
    jobs of another kind, how many not at all). A job left is timed by the mean wall time of the
    finished jobs of its kind, else of its protocol and budget for another target, else of its
    label budget's (other protocols)."""
    walls_by = {}
    for j in jobs:
        if done(j["folder"]):
            seconds = json.loads((Path(j["folder"]) / "summary.json").read_text())["wallSeconds"]
            for key in kinds_of(j):
                walls_by.setdefault(key, []).append(seconds)
    left = [j for j in jobs if not done(j["folder"])]
    seconds, rough, untimed = 0.0, 0, 0
    for j in left:
        keys = kinds_of(j)
        nearest = next((key for key in keys if key in walls_by), None)
        if nearest is None:
            untimed += 1
            continue
        rough += nearest != keys[0]
        seconds += sum(walls_by[nearest]) / len(walls_by[nearest])
    return len(left), seconds, rough, untimed


def status(args):
    study = Path(args.study)
    plan = load_plan(study)
    jobs = jobs_of(study.resolve(), plan, Path(__file__).resolve().parent.parent)
    finished = [j for j in jobs if done(j["folder"])]
    started = [j for j in jobs if Path(j["folder"]).exists() and not done(j["folder"])]
    print(f"study {study}: {len(finished)}/{len(jobs)} jobs done, {len(started)} started")
    left, seconds, rough, untimed = estimate_left(jobs)
    if left:
        print(f"  left: {left} jobs, ~{seconds / 3600:.1f} core-hours by the finished jobs of "
              f"their kind ({rough} by other targets' or protocols' only"
              + (f", {untimed} not timed" if untimed else "") + ")")
    for j in started:
        log = Path(j["folder"]) / "driver.log"
        last = log.read_text().strip().splitlines()[-1:] if log.exists() else []
        print(f"  {j['name']}: {last[0][:150] if last else '(no output yet)'}")
    return 0


def write_without_input_tensors(src, dst):
    """The same weights for drivers older than 9c8b83d (the RL campaigns' frozen d4eb9d9), which
    refuse the tensors input_mean / input_std and read the standardisation from meta: the
    tensors dropped after checking that meta holds the same numbers, and meta.checksum with them
    (it covered the tensors; the loader checks a checksum only where one exists)."""
    weights = json.loads(Path(src).read_text())
    meta = weights["meta"]
    for tensor, key in (("input_mean", "mean"), ("input_std", "std")):
        if weights.pop(tensor)["data"] != meta["standardisation"][key]:
            sys.exit(f"perception_study: {src}: tensor {tensor} differs from "
                     f"meta.standardisation.{key}; not converting")
    meta.pop("checksum", None)
    Path(dst).write_text(json.dumps(weights))
    return str(dst)


def select(args):
    """The rule in the module's docstring: STUDY's encoder for RL, copied to DIR/encoder.json with
    DIR/selection.json (the rule, every candidate's validation MSE, the choice, its checksum)."""
    study = Path(args.study)
    plan = load_plan(study)
    protocol, units = "full", max(plan["label_units"])
    target = next(iter(targets_of(plan)))
    validation = {}  # h -> seed -> validation MSE at the selected step
    for seed in plan["seeds"]:
        s = perceive_dir(study, protocol, units, seed, target, plan) / "summary.json"
        if not s.exists():
            sys.exit(f"perception_study: {s} is missing: the selection needs every seed of "
                     f"protocol {protocol} at {units:g} units (run the study on)")
        agents = json.loads(s.read_text())["agents"]
        for h in plan["horizons"]:
            validation.setdefault(h, {})[seed] = agents[f"h{h}"]["seeds"][0]["selectedValidationMse"]
    def choose(candidates):
        means = {h: sum(v.values()) / len(v) for h, v in candidates.items() if v}
        horizon = min(means, key=means.get)
        return means, horizon, min(candidates[horizon], key=candidates[horizon].get)

    # Collapsed encoders are no candidates (amendment of 2026-12-20: the collapsed h = 10 seed 5,
    # validation MSE 0.27 against 0.016-0.024 for all others, had decided the horizon alone).
    collapsed = {(h, k) for h in plan["horizons"] for k in plan["seeds"]
                 if is_collapsed(json.loads((pretrain_dir(study, h, k, plan) / "summary.json")
                                            .read_text()))}
    _, unamended_h, unamended_k = choose(validation)
    candidates = {h: {k: v for k, v in seeds.items() if (h, k) not in collapsed}
                  for h, seeds in validation.items()}
    means, horizon, seed = choose(candidates)
    source = pretrain_dir(study, horizon, seed, plan) / "encoder.json"
    out = Path(args.copy_to)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, out / "encoder.json")
    digest = hashlib.sha256((out / "encoder.json").read_bytes()).hexdigest()
    older = write_without_input_tensors(out / "encoder.json",
                                        out / "encoder-without-input-tensors.json")
    selection = {
        "rule": f"protocol {protocol}, {units:g} label units, target {target}: the horizon of "
                "lowest mean validation MSE over the seeds whose encoder did not collapse, then "
                "its seed of lowest validation MSE",
        "validationMse": {f"h{h}": {str(k): v for k, v in seeds.items()}
                          for h, seeds in validation.items()},
        "collapsed": [{"horizon": h, "seed": k} for h, k in sorted(collapsed)],
        "meanValidationMse": {f"h{h}": m for h, m in means.items()},
        "withCollapsed": {"horizon": unamended_h, "seed": unamended_k},
        "horizon": horizon, "seed": seed, "source": str(source), "sha256": digest,
        "withoutInputTensors": older}
    (out / "selection.json").write_text(json.dumps(selection, indent=1) + "\n")
    if collapsed:
        print("left out (collapsed): " + ", ".join(f"h = {h} seed {k}" for h, k in sorted(collapsed))
              + f"; with them the rule would take h = {unamended_h} seed {unamended_k}")
    print(f"selected h = {horizon} seed {seed} (mean validation MSE "
          + ", ".join(f"h{h} {m:.5g}" for h, m in means.items()) + f"): {out / 'encoder.json'}")
    return 0


def plan_command(args):
    study = Path(args.study)
    study.mkdir(parents=True, exist_ok=True)
    plan = json.loads(Path(args.plan).read_text()) if args.plan else DEFAULT_PLAN
    target = study / "study.json"
    if target.exists() and json.loads(target.read_text()) != plan:
        sys.exit(f"perception_study: {target} holds another plan; a changed protocol is "
                 "another study (use another folder)")
    target.write_text(json.dumps(plan, indent=1) + "\n")
    print(f"study: {target}: {len(jobs_of(study.resolve(), plan, Path('.')))} jobs")
    return 0


# ---- Statistics ----

def cell_statistics(baseline, pretrained):
    """Per-seed errors of the two arms (paired by seed) -> ratio, interval, tests."""
    from scipy import stats
    d = [math.log(b / p) for b, p in zip(baseline, pretrained)]
    n = len(d)
    mean = sum(d) / n
    out = {"seeds": n, "log_ratios": d, "ratio": math.exp(mean)}
    if n >= 2:
        sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1))
        half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)
        out["ci95"] = [math.exp(mean - half), math.exp(mean + half)]
        out["p"] = float(stats.ttest_1samp(d, 0.0).pvalue) if sd > 0 else (
            0.0 if mean != 0 else 1.0)
        out["p_wilcoxon"] = float(stats.wilcoxon(d, alternative="two-sided").pvalue) \
            if any(x != 0 for x in d) else 1.0
    else:
        out["ci95"], out["p"], out["p_wilcoxon"] = None, None, None
    return out


def holm(pvalues):
    """Holm's step-down adjusted p-values, in the given order."""
    order = sorted(range(len(pvalues)), key=lambda i: pvalues[i])
    adjusted, running = [0.0] * len(pvalues), 0.0
    for rank, i in enumerate(order):
        running = max(running, (len(pvalues) - rank) * pvalues[i])
        adjusted[i] = min(1.0, running)
    return adjusted


# The collapse signal (docs/pretrain-perceive.md) is ~1 for latents spread over the sphere and 0
# for an encoder that maps every frame to one point; the study's healthy runs end at 0.40-0.69.
# An encoder below this is "collapsed". Fixed on 2026-12-20, when pretraining h = 10 seed 5
# collapsed (0.00006 by step 1,400) and before any fine-tuning result existed.
COLLAPSED_BELOW = 0.01


def is_collapsed(pretrain_summary):
    return pretrain_summary["collapse"] < COLLAPSED_BELOW


@functools.lru_cache(maxsize=None)
def evaluations(folder):
    """A run's per-test MSEs by (agent, step), from its log.jsonl: read once, though every h's
    cells and both arms ask for it."""
    out = {}
    for line in (Path(folder) / "log.jsonl").read_text().splitlines():
        entry = json.loads(line)
        out[(entry["agent"], entry["step"])] = entry["test_mse"]
    return out


def errors_at_step(folder, agent, step):
    """One agent's MSE on each test set at one evaluation step."""
    try:
        return evaluations(str(folder))[(agent, step)]
    except KeyError:
        raise ValueError(f"{folder}/log.jsonl: no evaluation of {agent} at step {step}") from None


@functools.lru_cache(maxsize=None)
def constant_reference(folder):
    """The MSE on each test set of a predictor that ignores the taps and always answers the mean
    label of the labelled span's training part (the validation slice left out), or None when that
    mean is not known. A learned perception is worth something on a test only where it beats this.
    The mean is the driver's own (manifest target.labelMean) for a standardised target; for the
    paper's unstandardised obstacle_y it is the mean of obstacle_y over the training part's frames
    (train.h5), which the labels' lag shifts by a few units at most. Cached: every h's cell of
    a run asks for it."""
    import h5py
    import numpy as np
    folder = Path(folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    target, train = manifest["target"], manifest["train"]
    if target["labelMean"] != 0 or target["labelStd"] != 1:
        mean = target["labelMean"]
    elif target["name"] == "obstacle_y":
        with h5py.File(train["path"], "r") as f:
            mean = float(np.mean(
                f["obstacle_y"][: train["labelledFrames"] - train["validationFrames"]]))
    else:
        return None
    out = {}
    for name, t in json.loads((folder / "predictions.json").read_text())["tests"].items():
        labels = np.asarray(t["label"]) if "label" in t else \
            np.interp(t["label_time"], t["time"], t["obstacle_y"])
        out[name] = float(np.mean((labels - mean) ** 2))
    return {"label_mean": mean, "test_mse": out}


def read_cells(study, plan):
    """Per (h, protocol, units): the per-seed errors of the pretrained and the baseline arms."""
    cells, pretext = [], []
    for h in plan["horizons"]:
        for seed in plan["seeds"]:
            s = pretrain_dir(study, h, seed, plan) / "summary.json"
            if s.exists():
                summary = json.loads(s.read_text())
                cos = summary.get("validationCosines") or {}
                pretext.append({"horizon": h, "seed": seed, "learned": cos.get("learned"),
                                "persistence": cos.get("persistence"),
                                "collapse": summary["collapse"],
                                "collapsed": is_collapsed(summary),
                                "wall_seconds": summary["wallSeconds"]})
    for target, h, protocol, units in itertools.product(targets_of(plan), plan["horizons"],
                                                        plan["protocols"], plan["label_units"]):
        arms = {"seeds": [], "selected": {"baseline": [], "pretrained": []},
                "minimum": {"baseline": [], "pretrained": []}, "wall_seconds": 0.0, "unit": None,
                "per_test": {"baseline": [], "pretrained": []}, "constant": None}
        for seed in plan["seeds"]:
            s = perceive_dir(study, protocol, units, seed, target, plan) / "summary.json"
            if not s.exists():
                continue
            summary = json.loads(s.read_text())
            agents = summary["agents"]
            arms["seeds"].append(seed)
            for endpoint, key in (("selected", "selectedTestMse"), ("minimum", "minTestMse")):
                arms[endpoint]["baseline"].append(agents["baseline"]["seeds"][0][key])
                arms[endpoint]["pretrained"].append(agents[f"h{h}"]["seeds"][0][key])
            for arm, agent in (("baseline", "baseline"), ("pretrained", f"h{h}")):
                step = agents[agent]["seeds"][0]["selectedStep"]
                arms["per_test"][arm].append(errors_at_step(s.parent, agent, step))
            if arms["constant"] is None:  # the same for every seed: it depends on the labels only
                arms["constant"] = constant_reference(str(s.parent))
            arms["wall_seconds"] += summary["wallSeconds"]
            arms["unit"] = summary.get("target", {}).get("unit", "D")
        cells.append({"target": target, "horizon": h, "protocol": protocol, "label_units": units,
                      **arms})
    return cells, pretext


def per_test(cell):
    """Descriptive, beside the endpoint (no test, no correction): each test set's mean MSE per arm
    at its selected step, their ratio (exp of the mean per-seed log ratio, as the endpoint's) and
    the constant predictor's MSE on that test (constant_reference)."""
    out = {}
    for name in cell["per_test"]["baseline"][0]:
        b = [e[name] for e in cell["per_test"]["baseline"]]
        p = [e[name] for e in cell["per_test"]["pretrained"]]
        out[name] = {"baseline_mse": sum(b) / len(b), "pretrained_mse": sum(p) / len(p),
                     "ratio": cell_statistics(b, p)["ratio"],
                     "constant_mse": cell["constant"]["test_mse"][name]
                     if cell["constant"] else None}
    return out


def analyse(args):
    study = Path(args.study)
    plan = load_plan(study)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    raw, pretext = read_cells(study, plan)
    cells = []
    for c in raw:
        if len(c["seeds"]) == 0:
            continue
        sel = cell_statistics(c["selected"]["baseline"], c["selected"]["pretrained"])
        mini = cell_statistics(c["minimum"]["baseline"], c["minimum"]["pretrained"])
        cells.append({
            "target": c["target"], "horizon": c["horizon"], "protocol": c["protocol"],
            "label_units": c["label_units"], "seeds": c["seeds"],
            "endpoint": f"test MSE at the validation-selected step (({c['unit']})^2)",
            "baseline_mse": c["selected"]["baseline"], "pretrained_mse": c["selected"]["pretrained"],
            "ratio": sel["ratio"], "ci95": sel["ci95"], "p": sel["p"],
            "p_wilcoxon": sel["p_wilcoxon"], "log_ratios": sel["log_ratios"],
            "minimum_over_training": {
                "baseline_mse": c["minimum"]["baseline"],
                "pretrained_mse": c["minimum"]["pretrained"], "ratio": mini["ratio"],
                "ci95": mini["ci95"], "p": mini["p"], "p_wilcoxon": mini["p_wilcoxon"]},
            "per_test": per_test(c), "wall_seconds": c["wall_seconds"]})
    # Secondary, beside the primary: each cell without the seeds whose encoder (that h) collapsed.
    collapsed = {(p["horizon"], p["seed"]) for p in pretext if p["collapsed"]}
    for c in cells:
        keep = [i for i, k in enumerate(c["seeds"]) if (c["horizon"], k) not in collapsed]
        if len(keep) < len(c["seeds"]):
            ex = cell_statistics([c["baseline_mse"][i] for i in keep],
                                 [c["pretrained_mse"][i] for i in keep]) if keep else \
                {"ratio": None, "ci95": None, "p": None}
            c["excluding_collapsed"] = {"seeds": [c["seeds"][i] for i in keep],
                                        "ratio": ex["ratio"], "ci95": ex["ci95"], "p": ex["p"]}
    tested = [i for i, c in enumerate(cells) if c["p"] is not None]
    for i, adjusted in zip(tested, holm([cells[i]["p"] for i in tested])):
        cells[i]["p_holm"] = adjusted
    # Issue 26's table: per target, the paper's protocol (full fine-tuning, every label) and h.
    tasks = [{"name": f"{c['target']} (h = {c['horizon']})", "kind": "perception",
              "metric": c["endpoint"], "pretrained": sum(c["pretrained_mse"]) / len(c["seeds"]),
              "baseline": sum(c["baseline_mse"]) / len(c["seeds"]), "ratio": c["ratio"],
              "ci95": c["ci95"], "p": c["p"], "seeds": c["seeds"]}
             for c in cells if c["protocol"] == "full"
             and c["label_units"] == max(plan["label_units"])]
    summary = {"study": str(study), "plan": plan, "cells": cells, "pretext": pretext,
               "tasks": tasks, "cost": cost_of(raw, pretext, plan),
               "paper_ratio": plan["paper_ratio"],
               "complete": all(len(c["seeds"]) == len(plan["seeds"]) for c in raw)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(table(summary))
    if not args.no_plot:
        plot(summary, study, plan, out)
    return 0


def cost_of(raw, pretext, plan):
    """Wall time of the finished runs, each counted once: pretraining, and per (target, protocol,
    budget) the perceive runs (each trains every h's arm and the baseline, so every h's cell holds
    the same runs: the first h's are counted). Core-hours, as each run takes one core."""
    first = plan["horizons"][0]
    perceive = [{"target": c["target"], "protocol": c["protocol"], "label_units": c["label_units"],
                 "runs": len(c["seeds"]), "core_hours": c["wall_seconds"] / 3600,
                 "minutes_per_run": c["wall_seconds"] / 60 / len(c["seeds"])}
                for c in raw if c["horizon"] == first and c["seeds"]]
    seconds = [p["wall_seconds"] for p in pretext]
    pretrain = {"runs": len(seconds), "core_hours": sum(seconds) / 3600,
                "minutes_per_run": sum(seconds) / 60 / len(seconds) if seconds else None}
    return {"pretrain": pretrain, "perceive": perceive,
            "core_hours": pretrain["core_hours"] + sum(c["core_hours"] for c in perceive)}


def table(summary):
    lines = ["| target | h | protocol | label units | seeds | baseline MSE | pretrained MSE | ratio"
             " | 95% CI | p (t) | p (Wilcoxon) | p (Holm) | ratio of minima |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in summary["cells"]:
        mean = lambda v: sum(v) / len(v)  # noqa: E731
        ci = "-" if c["ci95"] is None else f"[{c['ci95'][0]:.2f}, {c['ci95'][1]:.2f}]"
        fmt = lambda p: "-" if p is None else f"{p:.3f}"  # noqa: E731
        lines.append(
            f"| {c['target']} | {c['horizon']} | {c['protocol']} | {c['label_units']:g} | "
            f"{len(c['seeds'])} | "
            f"{mean(c['baseline_mse']):.4f} | {mean(c['pretrained_mse']):.4f} | {c['ratio']:.2f} |"
            f" {ci} | {fmt(c['p'])} | {fmt(c['p_wilcoxon'])} | {fmt(c.get('p_holm'))} | "
            f"{c['minimum_over_training']['ratio']:.2f} |")
    return "\n".join(lines)


def plot(summary, study, plan, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # The ratio against the label budget, one line per (h, protocol), the paper's 1.61 beside it.
    # On a log axis, since the ratio and its t interval are symmetric in log; each line is
    # shifted a little along x so that the intervals of one budget do not hide each other.
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    first = next(iter(targets_of(plan)))  # the figures show the first target (the paper's)
    lines = list(itertools.product(plan["horizons"], plan["protocols"]))
    for i, (h, protocol) in enumerate(lines):
        mine = sorted((c for c in summary["cells"] if c["horizon"] == h and c["target"] == first
                       and c["protocol"] == protocol), key=lambda c: c["label_units"])
        if not mine:
            continue
        shift = 1.06 ** (i - (len(lines) - 1) / 2)
        x = [c["label_units"] * shift for c in mine]
        y = [c["ratio"] for c in mine]
        lo = [c["ratio"] - (c["ci95"] or [c["ratio"]] * 2)[0] for c in mine]
        hi = [(c["ci95"] or [c["ratio"]] * 2)[1] - c["ratio"] for c in mine]
        style = "-" if h == plan["horizons"][0] else "--"
        colour = f"C{list(plan['protocols']).index(protocol)}"
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", ms=4, capsize=3, ls=style, color=colour,
                    label=f"h = {h}, {protocol}")
    ax.axhline(plan["paper_ratio"], color="k", ls=":", lw=1,
               label=f"paper ({plan['paper_ratio']:.2f})")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(plan["label_units"])
    ax.set_xticklabels([f"{u:g}" for u in plan["label_units"]])
    ax.minorticks_off()
    ticks = sorted([0.25, 0.5, 1, 2, 4, round(plan["paper_ratio"], 2)])
    ax.set_yticks(ticks)
    ax.set_yticklabels([f"{t:g}" for t in ticks])
    ax.set_xlabel("labelled time units")
    ax.set_ylabel("baseline / pretrained test MSE (selected step)")
    ax.set_title("What pretraining buys: ratio with 95% interval over seeds (> 1: it helps)")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "ratio_vs_budget.png", dpi=120)
    plt.close(fig)

    # The paper's loss curves: full fine-tuning on every label, train and test, each arm's seeds.
    units = max(plan["label_units"])
    protocol = "full" if "full" in plan["protocols"] else next(iter(plan["protocols"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for seed in plan["seeds"]:
        log = perceive_dir(study, protocol, units, seed, first, plan) / "log.jsonl"
        if not log.exists():
            continue
        lines = [json.loads(l) for l in log.read_text().splitlines()]
        for i, agent in enumerate(["baseline"] + [f"h{h}" for h in plan["horizons"]]):
            mine = [l for l in lines if l["agent"] == agent]
            steps = [l["step"] for l in mine]
            for ax, key in zip(axes, ("train_mse", "test_mse_mean")):
                ax.plot(steps, [l[key] for l in mine], color=f"C{i}", lw=0.8, alpha=0.7,
                        label=agent if seed == plan["seeds"][0] else None)
    for ax, title in zip(axes, ("train MSE", "mean test MSE")):
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_title(f"{title} ({protocol}, {units:g} labelled units)")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("MSE (D^2)")
    fig.tight_layout()
    fig.savefig(out / "loss_curves.png", dpi=120)
    plt.close(fig)

    # Inferred vs real obstacle trajectories on the test sets (first seed, selected steps).
    predictions = perceive_dir(study, protocol, units, plan["seeds"][0], first, plan) \
        / "predictions.json"
    if predictions.exists():
        p = json.loads(predictions.read_text())
        tests = list(p["tests"])
        fig, axes = plt.subplots(len(tests), 1, figsize=(10, 2.2 * len(tests)), squeeze=False)
        for ax, name in zip(axes[:, 0], tests):
            t = p["tests"][name]
            ax.plot(t["time"], t["obstacle_y"], color="k", lw=1.2, label="real")
            for i, agent in enumerate(["baseline"] + [f"h{h}" for h in plan["horizons"]]):
                if agent in p["agents"]:
                    ax.plot(t["label_time"], p["agents"][agent][0]["prediction"][name],
                            color=f"C{i}", lw=0.8, label=agent)
            ax.set_ylabel(f"{name}: y / D")
        axes[0, 0].legend(fontsize=8, ncol=4)
        axes[-1, 0].set_xlabel("time")
        fig.tight_layout()
        fig.savefig(out / "trajectories.png", dpi=110)
        plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan")
    p.add_argument("study")
    p.add_argument("--plan", help="a plan JSON instead of the paper-scale default")
    p.set_defaults(func=plan_command)
    p = sub.add_parser("run")
    p.add_argument("study")
    p.add_argument("--driver", required=True)
    p.add_argument("--jobs", type=int, default=2)
    p.set_defaults(func=run)
    p = sub.add_parser("status")
    p.add_argument("study")
    p.set_defaults(func=status)
    p = sub.add_parser("analyse")
    p.add_argument("study")
    p.add_argument("--out", required=True)
    p.add_argument("--no-plot", action="store_true")
    p.set_defaults(func=analyse)
    p = sub.add_parser("select")
    p.add_argument("study")
    p.add_argument("--copy-to", required=True, help="DIR for encoder.json and selection.json")
    p.set_defaults(func=select)
    args = parser.parse_args()
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
