#!/usr/bin/python3
"""`tools/campaign.sh analyse` on a fabricated rl-paperSmall campaign: refused while one run is an
episode short (and nothing written), then, once every run is finished, the result in
data/rl/campaign/ (summary.json with every run and the exact test, the figure, each run's logs),
and the results doc's section made from it. Then rl-lift-paperSmall, in a checkout without
rl-paperSmall's runs: its references re-scored from the logs data/rl/campaign/ holds."""
import json
import os
import shutil
import subprocess
import sys
import tempfile

here = os.path.dirname(os.path.abspath(__file__))
repo = os.path.join(here, "..", "..")
PLAN = {"pretrained": 5, "baseline": 5, "random": 3, "stationary": 1}
CD = {"pretrained": 0.6, "baseline": 0.7, "random": 0.9, "stationary": 0.65}
LIFT_STD = {"pretrained": 0.3, "baseline": 0.4, "random": 0.8, "stationary": 0.5}


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


def make_run(out, encoder, seed, episodes, planned=100):
    """EPISODES episodes of 10 units, one action each, at a constant Cd: every pretrained run
    below every baseline run (fully separated arms). The learners log their updates; baseline
    seed 0's critic gives every state the same value (explained variance 0) from episode 51."""
    folder = os.path.join(out, f"{encoder}-seed{seed}")
    os.makedirs(folder)
    cd, lift_std, t = CD[encoder] + 0.01 * seed, LIFT_STD[encoder] + 0.01 * seed, 150.0
    with open(os.path.join(folder, "log.jsonl"), "w") as f:
        for k in range(1, episodes + 1):
            action = {"t_start": t, "t_end": t + 10,
                      "reward_parts": {"drag": cd, "lift_std": lift_std}}
            line = {"episode": k, "encoder": encoder, "seed": seed, "mean_cd": cd,
                    "t_start": t, "t_end": t + 10, "wall_s": 80.0, "actions": [action]}
            if encoder in ("pretrained", "baseline"):
                dead = encoder == "baseline" and seed == 0 and k > 50
                line.update(explained_variance=0.0 if dead else 0.3, approx_kl=0.01,
                            clip_fraction=0.1, advantage_step_correlation=-0.2)
            f.write(json.dumps(line) + "\n")
            t += 10
    with open(os.path.join(folder, "manifest.json"), "w") as f:
        json.dump({"config": {"episodes": planned}}, f)
    with open(os.path.join(folder, "trajectory.jsonl"), "w") as f:
        for k in range(1, episodes + 1):
            t0 = 150.0 + 10 * (k - 1)
            f.write(json.dumps({"episode": k, "time": [t0, t0 + 5, t0 + 10],
                                "agent_y": [0.0, 0.1, 0.2], "agent_cd": [cd, cd, cd]}) + "\n")


with tempfile.TemporaryDirectory() as tmp:
    os.makedirs(os.path.join(tmp, "tools"))
    for tool in ("campaign.sh", "rl_progress.py", "rl_campaign.py", "plot_rl.py", "plot_flow.py",
                 "foam_io.py"):
        shutil.copy(os.path.join(repo, "tools", tool), os.path.join(tmp, "tools"))
    out = os.path.join(tmp, "runs", "rl-paperSmall", "out")
    for encoder, runs in PLAN.items():
        for seed in range(runs):
            short = encoder == "baseline" and seed == 4
            make_run(out, encoder, seed, 99 if short else 100)
    analyse = [os.path.join(tmp, "tools", "campaign.sh"), "analyse", "rl-paperSmall"]
    dest = os.path.join(tmp, "data", "rl", "campaign")

    result = subprocess.run(analyse, capture_output=True, text=True)
    check(result.returncode == 1 and "not finished (arms with runs left: baseline" in result.stderr,
          f"a campaign one episode short: {result.returncode} {result.stderr}")
    check(not os.path.exists(os.path.join(dest, "summary.json")), "a partial campaign was analysed")

    shutil.rmtree(os.path.join(out, "baseline-seed4"))
    make_run(out, "baseline", 4, 100)
    result = subprocess.run(analyse, capture_output=True, text=True)
    check(result.returncode == 0, f"analyse failed: {result.stdout}{result.stderr}")
    with open(os.path.join(dest, "summary.json")) as f:
        summary = json.load(f)
    check(len(summary["runs"]) == 14, f"{len(summary['runs'])} runs in the summary")
    p = summary["tests"]["pretrained_vs_baseline"]["p"]
    check(abs(p - 2 / 252) < 1e-12, f"pretrained vs baseline p = {p}, expected 2/252")
    check(os.path.exists(os.path.join(dest, "campaign.png")) and
          os.path.exists(os.path.join(dest, "trajectories.png")), "no figures")
    for name in ("log.jsonl", "trajectory.jsonl", "manifest.json"):
        with open(os.path.join(dest, "runs", "random-seed2", name)) as a, \
                open(os.path.join(out, "random-seed2", name)) as b:
            check(a.read() == b.read(), f"runs/random-seed2/{name} is not the run's")

    # The results doc's section from that summary: the runs' table, the tests, the stationary
    # run's drift with its flow times (episodes 1-20 at t 150-350, 81-100 at t 950-1150).
    sys.path.insert(0, os.path.join(repo, "tools"))
    import make_results_doc  # noqa: E402
    from pathlib import Path
    make_results_doc.ROOT, make_results_doc.DATA = Path(tmp), Path(tmp) / "data"
    page = make_results_doc.Page()
    make_results_doc.rl_campaign_section(page)
    text = page.text()
    check(all(f"\n| baseline | {k} | 100 | {0.7 + 0.01 * k:g} |" in text for k in range(5)) and
          "pretrained_vs_baseline p = 0.00794" in text,
          f"the results section's table or test:\n{text}")
    check("| baseline | 0 | 100 | 50 (every one from 51) | 0.01 | 0.1 | 0.15 | 0.2 |" in text and
          "| pretrained | 0 | 100 | 0 | 0.01 | 0.1 | 0.3 | 0.2 |" in text,
          f"the results section's table of the learners' updates:\n{text}")
    check("over episodes 1-20 (t 150-350): 0.65; over 81-100 (t 950-1150): 0.65, a drift of 0 "
          "with the flow time" in text, f"the results section's drift line:\n{text}")

    # rl-lift-paperSmall: 3 seeds an arm of 50 episodes, analysed over episodes 41-50 under the
    # lift std, with rl-paperSmall's runs gone (a fresh checkout): the references' lift std comes
    # from data/rl/campaign/runs, which the analysis above wrote.
    shutil.rmtree(os.path.join(tmp, "runs", "rl-paperSmall"))
    lift_out = os.path.join(tmp, "runs", "rl-lift-paperSmall", "out")
    for encoder in ("pretrained", "baseline"):
        for seed in range(3):
            make_run(lift_out, encoder, seed, 50, planned=50)
    analyse[-1] = "rl-lift-paperSmall"
    result = subprocess.run(analyse, capture_output=True, text=True)
    check(result.returncode == 0,
          f"analyse rl-lift-paperSmall failed: {result.stdout}{result.stderr}")
    with open(os.path.join(tmp, "data", "rl", "lift", "summary.json")) as f:
        lift = json.load(f)
    refs = lift["references"]
    check(refs["from"] == os.path.join("data", "rl", "campaign", "runs"),
          f"references from {refs['from']}")
    check(abs(refs["stationary_lift_std"] - 0.5) < 1e-12 and
          abs(refs["random_lift_std"] - 0.81) < 1e-12, f"the references' lift std: {refs}")
    learners = [r for r in lift["runs"] if r["encoder"] in ("pretrained", "baseline")]
    check(len(learners) == 6 and all(r["episodes"] == 50 for r in learners),
          f"lift runs: {learners}")
    p = lift["tests"]["pretrained_vs_baseline"]["p"]
    check(abs(p - 2 / 20) < 1e-12, f"lift pretrained vs baseline p = {p}, expected 2/20")

    # Its results section: each run's endpoint under the lift std, the references, the test.
    page = make_results_doc.Page()
    make_results_doc.rl_lift_section(page)
    text = page.text()
    check("## A second RL task: lift-fluctuation reduction" in text and
          all(f"\n| baseline | {k} | 50 | {LIFT_STD['baseline'] + 0.01 * k:g} |" in text
              for k in range(3)) and
          "References: stationary 0.5, random 0.81." in text and
          "pretrained_vs_baseline p = 0.1 (smallest possible 0.1" in text,
          f"the lift task's results section:\n{text}")
print("campaign analyse: OK")
