#!/usr/bin/python3
"""tools/rl_campaign.py on fabricated logs whose answers are known by hand: the time-weighted
endpoint, the exact permutation p of 5 against 5 fully separated runs (2 of the 252 splits are
as extreme, so p = 2/252), the sign-flip p against a reference (2 of 2^5 flips), each test's
smallest possible p, the difference from a reference with its t interval, the Welch interval of
pretrained - baseline, the moves' distance from the centreline, a run too short for the
endpoint window, and the runs' folder named relative to the repository."""
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tools"))
import rl_campaign  # noqa: E402


def write_run(out, encoder, seed, cds, durations, lift=None, ys=None):
    """An episode k has mean Cd cds[k] and two actions (durations 1/4 and 3/4 of the episode's)
    whose lift_std parts are lift[k] and 2 lift[k]: the episode's lift_std is 1.75 lift[k]. Its
    moves go to ys[k] and -ys[k] (default 0.5), so it keeps |y'| = ys[k]."""
    folder = os.path.join(out, f"{encoder}-seed{seed}")
    os.makedirs(folder)
    t = 150.0
    lift = lift or [0.0] * len(cds)
    ys = ys or [0.5] * len(cds)
    with open(os.path.join(folder, "log.jsonl"), "w") as f:
        for k, (cd, duration) in enumerate(zip(cds, durations), start=1):
            # The drag parts: cd - 0.1 and cd + 0.1, so an episode's per-action mean is cd.
            actions = [{"t_start": t, "t_end": t + duration / 4, "y_target": ys[k - 1],
                        "reward_parts": {"lift_std": lift[k - 1], "drag": cd - 0.1}},
                       {"t_start": t + duration / 4, "t_end": t + duration,
                        "y_target": -ys[k - 1],
                        "reward_parts": {"lift_std": 2 * lift[k - 1], "drag": cd + 0.1}}]
            line = {"episode": k, "encoder": encoder, "seed": seed, "mean_cd": cd,
                    "t_start": t, "t_end": t + duration, "actions": actions}
            t += duration
            f.write(json.dumps(line) + "\n")


def check(condition, message):
    if not condition:
        print("FAILED:", message)
        sys.exit(1)


with tempfile.TemporaryDirectory() as out:
    # Episodes 1-2 outside the window, 3-4 inside: endpoint = (c3 d3 + c4 d4) / (d3 + d4).
    for seed in range(5):
        write_run(out, "pretrained", seed, [0.9, 0.9, 0.40 + 0.01 * seed, 0.50 + 0.01 * seed],
                  [10, 10, 10, 30], ys=[0.5, 0.5, 0.1, 0.3])
        write_run(out, "baseline", seed, [0.9, 0.9, 0.60 + 0.01 * seed, 0.70 + 0.01 * seed],
                  [10, 10, 10, 30])
    write_run(out, "stationary", 0, [0.64, 0.64, 0.6, 0.6], [10, 10, 10, 10], [0.8] * 4)
    write_run(out, "random", 0, [1.0, 1.0, 0.95, 0.97], [20, 20, 20, 20])
    write_run(out, "random", 1, [1.0, 1.0], [20, 20])  # stopped early: no endpoint
    summary, _ = rl_campaign.campaign(out, 3, 4)

    pretrained0 = [r for r in summary["runs"] if r["encoder"] == "pretrained" and r["seed"] == 0]
    check(abs(pretrained0[0]["endpoint_cd"] - (0.40 * 10 + 0.50 * 30) / 40) < 1e-12,
          f"time-weighted endpoint {pretrained0[0]['endpoint_cd']}")
    # Each action alike: episodes 3 and 4 weigh the same although 4 lasts three times longer.
    check(abs(pretrained0[0]["per_action_cd"] - (0.40 + 0.50) / 2) < 1e-12,
          f"per-action mean {pretrained0[0]['per_action_cd']}")
    check(abs(summary["per_action"]["arms"]["baseline"] - (0.62 + 0.72) / 2) < 1e-12 and
          abs(summary["per_action"]["pretrained_vs_baseline_p"] - 2 / 252) < 1e-12,
          f"per-action summary {summary['per_action']}")
    # Episodes 3 and 4 keep |y'| 0.1 for 10 units and 0.3 for 30: (0.1 10 + 0.3 30) / 40.
    check(abs(pretrained0[0]["mean_abs_target_y"] - 0.25) < 1e-12,
          f"distance from the centreline {pretrained0[0]['mean_abs_target_y']}")
    short = [r for r in summary["runs"] if r["encoder"] == "random" and r["seed"] == 1]
    check(short[0]["endpoint_cd"] is None and short[0]["mean_abs_target_y"] is None,
          "a run without the window has no endpoint and no distance")
    check(abs(summary["references"]["stationary_cd"] - 0.6) < 1e-12, "stationary reference")
    check(abs(summary["references"]["random_cd"] - 0.96) < 1e-12, "random reference (one run)")
    # The stationary run's drift: episodes 1-2 (t 150-170) at 0.64 against the window's 0.6.
    d = summary["references"]["stationary_drift"][0]
    check(d["early_episodes"] == [1, 2] and d["early_t"] == [150, 170] and
          d["late_t"] == [170, 190] and abs(d["early"] - 0.64) < 1e-12 and
          abs(d["difference"] + 0.04) < 1e-12, f"stationary drift {d}")
    p = summary["tests"]["pretrained_vs_baseline"]["p"]
    check(abs(p - 2 / 252) < 1e-12, f"exact permutation p {p}, expected 2/252")
    # Endpoints 0.475 + 0.01 s and 0.675 + 0.01 s: difference -0.2, each arm's variance
    # 0.01^2 2.5, so the Welch standard error is 0.01 and its degrees of freedom 8.
    ci = summary["tests"]["pretrained_vs_baseline"]["ci95"]
    half = 2.306004135204166 * 0.01  # t(0.975, 8) * 0.01
    check(abs(ci[0] - (-0.2 - half)) < 1e-9 and abs(ci[1] - (-0.2 + half)) < 1e-9,
          f"Welch interval of pretrained - baseline {ci}")
    # Every pretrained endpoint lies below 0.6: 2 of the 32 sign patterns are as extreme.
    p = summary["tests"]["pretrained_vs_stationary"]["p"]
    check(abs(p - 2 / 32) < 1e-12, f"sign-flip p {p}, expected 2/32")
    # That is the floor of 5 sign flips (p < 0.05 is out of reach), so the test carries the mean
    # difference, 0.495 - 0.6, and its t interval (differences -0.125 ... -0.085, sd 0.0158).
    t = summary["tests"]["pretrained_vs_stationary"]
    check(abs(t["p_min"] - 2 / 32) < 1e-12 and
          abs(summary["tests"]["pretrained_vs_baseline"]["p_min"] - 2 / 252) < 1e-12,
          f"p floors {t['p_min']}, {summary['tests']['pretrained_vs_baseline']['p_min']}")
    half = 2.7764451051977987 * 0.01 * (2.5 ** 0.5) / (5 ** 0.5)  # t(0.975, 4) sd / sqrt(5)
    check(abs(t["difference"] + 0.105) < 1e-12 and abs(t["ci95"][0] - (-0.105 - half)) < 1e-9 and
          abs(t["ci95"][1] - (-0.105 + half)) < 1e-9, f"difference and interval {t}")
    check(summary["arms"]["baseline"]["n"] == 5, "five baseline runs")
    task = summary["task"]
    check(task["name"] == "rl: cd" and task["ci95"][0] < task["ratio"] < task["ci95"][1] and
          task["ci95"][0] > 1, f"the drag task's ratio inside its interval, above 1: {task}")

    # Another task's learners (lift_std), its references re-scored from the first folder's logs.
    other = os.path.join(out, "lift")
    for seed in range(3):
        write_run(other, "pretrained", seed, [0.9] * 4, [10, 10, 10, 30], [1, 1, 0.2, 0.4])
        write_run(other, "baseline", seed, [0.9] * 4, [10, 10, 10, 30], [1, 1, 0.6, 0.6])
    write_run(other, "random", 7, [0.9] * 4, [10] * 4, [5] * 4)  # left out: --references
    summary, _ = rl_campaign.campaign(other, 3, 4, "lift_std", references=out)
    p0 = [r for r in summary["runs"] if r["encoder"] == "pretrained"][0]
    check(abs(p0["endpoint_lift_std"] - 1.75 * (0.2 * 10 + 0.4 * 30) / 40) < 1e-12,
          f"lift_std endpoint {p0['endpoint_lift_std']}: each action weighs by its duration")
    check(abs(summary["references"]["stationary_lift_std"] - 1.75 * 0.8) < 1e-12,
          "the stationary reference re-scored from the other folder's logs")
    check(not any(r["seed"] == 7 for r in summary["runs"]), "this folder's own references left out")
    p = summary["tests"]["pretrained_vs_baseline"]["p"]
    check(abs(p - 2 / 20) < 1e-12, f"3 against 3 fully separated: p = 2/20, got {p}")
    check(abs(summary["tests"]["baseline_vs_stationary"]["p_min"] - 2 / 8) < 1e-12,
          "3 sign flips: p cannot go below 2/8")
    # Issue 26's row: per seed baseline 1.75 * 0.6 against pretrained 1.75 * 0.35 (time-weighted
    # 0.2 and 0.4), the same ratio 0.6 / 0.35 for every seed, so no interval.
    task = summary["task"]
    check(task["kind"] == "rl" and task["seeds"] == [0, 1, 2], f"task row {task}")
    check(abs(task["ratio"] - 0.6 / 0.35) < 1e-12, f"task ratio {task['ratio']}")
    check(task["ci95"] is None and task["p"] == p, f"task interval and p {task}")

# learning_health on fabricated updates: episodes 1-2 with a critic that follows the returns,
# 3-5 with one that gives every state the same value (EV 0 up to rounding), so 3 of 5 updates
# are constant, every one from episode 3; then a run whose critic recovers at its last update.
def update(episode, ev, kl, corr):
    return {"episode": episode, "explained_variance": ev, "approx_kl": kl,
            "clip_fraction": 2 * kl, "advantage_step_correlation": corr}


lines = [update(1, 0.4, 0.01, -0.9), update(2, -0.2, 0.03, 0.5), update(3, 0.0, 0.02, 0.1),
         update(4, -2.220446049250313e-16, 0.05, -0.3), update(5, 4.4e-16, 0.04, 0.2)]
h = rl_campaign.learning_health(lines)
check(h["updates"] == 5 and h["constant_value_updates"] == 3 and
      h["constant_value_from_episode"] == 3, f"constant critic counted: {h}")
check(abs(h["median_approx_kl"] - 0.03) < 1e-15 and abs(h["median_clip_fraction"] - 0.06) < 1e-15
      and abs(h["median_abs_advantage_step_correlation"] - 0.3) < 1e-15 and
      abs(h["median_explained_variance"]) < 1e-15, f"medians: {h}")
h = rl_campaign.learning_health(lines + [update(6, 0.1, 0.01, 0.0)])
check(h["constant_value_updates"] == 3 and h["constant_value_from_episode"] is None,
      f"a critic that responds again at the last update: {h}")
check(rl_campaign.learning_health([{"episode": 1, "mean_cd": 0.6}]) is None,
      "a reference run has no updates")
# The summary names its runs' folder relative to the repository when inside it (it is committed),
# as given when outside.
repository = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
check(rl_campaign.repository_path(os.path.join(repository, "runs", "x", "out")) ==
      os.path.join("runs", "x", "out"), "a folder inside the repository")
check(rl_campaign.repository_path("/elsewhere/out") == "/elsewhere/out", "a folder outside it")
check(rl_campaign.repository_path(repository + "-other/out") == repository + "-other/out",
      "a sibling folder whose name begins like the repository's")
print("rl_campaign: all checks passed")
