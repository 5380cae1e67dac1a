#!/usr/bin/python3
"""The RL campaign's result from a `driver rl --out OUT` folder (issue 22): endpoints, references,
exact permutation tests, the learning-curve figure, and OUT/summary-campaign.json.

    tools/rl_campaign.py OUT [--first 81 --last 100] [--metric cd] [--references DIR]
                             [--json FILE] [--figure FILE.png]

The endpoint of a run is its time-weighted mean agent Cd over episodes FIRST..LAST (fixed before
the runs: the paper's last fifth), i.e. the mean over every sample of those episodes (samples
are evenly spaced in time, so an episode weighs by its duration). `--metric` takes instead one of
the reward parts every action logs (drag, power, station, lift_std: docs/rl.md), weighted by the
action's duration; the summary's keys end in the metric's name (endpoint_cd, stationary_cd, ...).
References: `stationary` (held on the centreline) and `random` (uniform random actions) runs in
the same OUT, or in `--references DIR` (another task's runs from the same developed flow: every
action's logged parts re-score them under this metric), over the same episodes.
Tests (scipy.stats.permutation_test, exact):
  pretrained_vs_baseline   two-sided, difference of the mean endpoints, every split of the
                           pooled runs (C(10, 5) = 252 for 5 + 5)
  <arm>_vs_stationary      two-sided sign-flip test of endpoint - stationary (2^n flips)
  <arm>_vs_random          the same against the mean random endpoint
Each test also holds `p_min`, the smallest p its exact test can give with these runs (2 / the
number of permutations): 2/252 for 5 + 5, but 2/32 = 0.0625 for a sign-flip of 5 runs, so no arm
can reach p < 0.05 against a reference, however far below it every run ends (2/8 for 3 runs).
The arm-vs-reference tests therefore also hold `difference` (mean endpoint - reference) and its
95% t interval `ci95` (scipy.stats.ttest_1samp, the reference taken as fixed): an arm is read as
below a reference when the whole interval is (declared in session 22, before any endpoint of
the campaign was computed).
The summary holds `runs` (encoder, seed, episodes, actions_per_episode, endpoint_<metric>,
per_action_<metric>, mean_abs_target_y), `references` (stationary_<metric>, random_<metric>;
stationary_drift, descriptive: the stationary run's level over its first episodes, as many as
the window holds, against the window, with their flow times, since the learners' windows fall
at other flow times), `arms` (mean, std, n per encoder), `tests` (p, p_min; pretrained vs
baseline also difference, ci95; against a reference also difference, ci95), `task` (issue 26's
row: see task_row) and `per_action`: secondary and descriptive, the mean of the reward part over
the same actions with each action alike, which is what PPO optimises (an action's reward is its
move's mean, whatever the move's duration), beside the time-weighted endpoint, which is what is
scored.
Each learner run also holds `learning` (learning_health: how its updates went, descriptive, not
an endpoint; added in session 24 after baseline seed 0's logs showed a critic whose output no
longer depended on the state, before any endpoint was computed).
Two descriptive additions, made in session 31 after rl-paperSmall's endpoints had been read (so
neither is a test fixed in advance): each run's `mean_abs_target_y`, how far from the centreline
its moves went over the window (centreline_distance), and `ci95` on pretrained_vs_baseline, the
Welch 95% t interval of the difference of the mean endpoints (welch_interval): the size of an
effect the runs cannot exclude, beside the permutation p.
"""
import argparse
import glob
import json
import math
import os

import numpy as np
from scipy import stats


def read_log(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


METRICS = {"cd": "mean agent Cd", "drag": "mean agent Cd (reward part)",
           "power": "mean |Cl vy|", "station": "mean (|y| - stationY)^2",
           "lift_std": "standard deviation of the agent's Cl over a move"}


def episode_value(line, metric):
    """(value, duration) of one episode: its mean Cd, or its actions' `metric` part weighted by
    each action's duration."""
    if metric == "cd":
        return line["mean_cd"], line["t_end"] - line["t_start"]
    durations = [a["t_end"] - a["t_start"] for a in line["actions"]]
    parts = [a["reward_parts"][metric] for a in line["actions"]]
    return sum(p * d for p, d in zip(parts, durations)) / sum(durations), sum(durations)


def window(lines, first, last):
    """The log lines of episodes first..last (1-based, inclusive), or None if the run has not
    finished them all."""
    chosen = [l for l in lines if first <= l["episode"] <= last]
    return chosen if len(chosen) == last - first + 1 else None


def endpoint(lines, first, last, metric="cd"):
    """Time-weighted mean of `metric` over episodes first..last (1-based, inclusive)."""
    chosen = window(lines, first, last)
    if chosen is None:
        return None
    values = [episode_value(l, metric) for l in chosen]
    return sum(v * w for v, w in values) / sum(w for _, w in values)


def reward_part(metric):
    """The reward part a metric is read from: the episode's mean Cd is the drag part's."""
    return "drag" if metric == "cd" else metric


def per_action(lines, first, last, metric="cd"):
    """Mean of the metric's reward part over the actions of episodes first..last, each action
    alike: the quantity the reward (one number an action, whatever its duration) optimises,
    beside the time-weighted endpoint, which is what is scored."""
    chosen = window(lines, first, last)
    if chosen is None:
        return None
    values = [a["reward_parts"][reward_part(metric)] for l in chosen for a in l["actions"]]
    return sum(values) / len(values)


def centreline_distance(lines, first, last):
    """Time-weighted mean |y'| of the moves' targets over episodes first..last (each target
    weighted by its move's duration), in D: where a run ended up moving, 0 for one held on the
    centreline. Descriptive; None without the window or without logged targets."""
    chosen = window(lines, first, last)
    if chosen is None:
        return None
    actions = [a for l in chosen for a in l["actions"]]
    if not actions or any("y_target" not in a for a in actions):
        return None
    durations = [a["t_end"] - a["t_start"] for a in actions]
    return sum(abs(a["y_target"]) * d for a, d in zip(actions, durations)) / sum(durations)


def by_encoder(runs, key):
    """The runs' values of `key` per encoder, leaving out runs without one."""
    out = {}
    for r in runs:
        if r[key] is not None:
            out.setdefault(r["encoder"], []).append(r[key])
    return out


def difference_of_means(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def permutation_p(a, b):
    """Exact two-sided p of mean(a) - mean(b) over every split of the pooled values."""
    if len(a) < 2 or len(b) < 2:
        return None
    result = stats.permutation_test((np.asarray(a), np.asarray(b)), difference_of_means,
                                    permutation_type="independent", alternative="two-sided",
                                    n_resamples=np.inf, vectorized=True)
    return float(result.pvalue)


def welch_interval(a, b, level=0.95):
    """The Welch t interval of mean(a) - mean(b) (unequal variances; Welch-Satterthwaite degrees
    of freedom, scipy.stats.t), or None where it is undefined."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2:
        return None
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    if va + vb == 0:
        return None
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = stats.t.ppf(0.5 + level / 2, dof) * math.sqrt(va + vb)
    d = a.mean() - b.mean()
    return [float(d - half), float(d + half)]


def exact_p_floor(permutations):
    """The smallest two-sided p of an exact permutation test: the observed arrangement and its
    mirror are the only ones as extreme."""
    return min(1.0, 2.0 / permutations)


def against_reference(values, reference):
    """The sign-flip test of values against a reference, with the mean difference and its 95% t
    interval (the reference as a fixed number)."""
    if not values or reference is None:
        return {"p": None, "p_min": None, "difference": None, "ci95": None}
    d = np.asarray(values) - reference
    ci = None
    # Differences equal but for rounding (as when every run ends alike) have no interval.
    if len(d) >= 2 and np.ptp(d) > 1e-12 * max(1.0, float(np.abs(d).max())):
        interval = stats.ttest_1samp(d, 0.0).confidence_interval(0.95)
        ci = [float(interval.low), float(interval.high)]
    return {"p": sign_flip_p(values, reference), "p_min": exact_p_floor(2 ** len(d)),
            "difference": float(d.mean()), "ci95": ci}


def sign_flip_p(values, reference):
    """Exact two-sided p that the values' mean differs from `reference` (every sign flip)."""
    if len(values) < 2 or reference is None:
        return None
    d = np.asarray(values) - reference
    result = stats.permutation_test((d,), lambda x, axis=-1: np.mean(x, axis=axis),
                                    permutation_type="samples", alternative="two-sided",
                                    n_resamples=np.inf, vectorized=True)
    return float(result.pvalue)


REFERENCES = ("stationary", "random")

# An update whose explained variance is within this of 0: the critic gave every state of the
# episode the same value (then 1 - var(returns - c) / var(returns) is 0 up to rounding, ~1e-16).
CONSTANT_VALUE_EV = 1e-9


def learning_health(lines):
    """How a learner's updates went (descriptive): the updates whose critic gave every state the
    same value (its perception no longer responds to the taps, e.g. a layer of dead ReLUs; the
    advantages are then the returns less a constant, a state-blind baseline), the first episode
    from which every update was so, and the median approx KL, clip fraction, explained variance
    and |correlation of the advantages with the step index| over all updates. None for a run
    that does not learn."""
    updates = [l for l in lines if "explained_variance" in l]
    if not updates:
        return None
    constant = [abs(l["explained_variance"]) < CONSTANT_VALUE_EV for l in updates]
    constant_from = None
    for line, is_constant in zip(reversed(updates), reversed(constant)):
        if not is_constant:
            break
        constant_from = line["episode"]

    def median(key, f=float):
        return float(np.median([f(l[key]) for l in updates]))

    return {"updates": len(updates), "constant_value_updates": int(sum(constant)),
            "constant_value_from_episode": constant_from,
            "median_approx_kl": median("approx_kl"),
            "median_clip_fraction": median("clip_fraction"),
            "median_explained_variance": median("explained_variance"),
            "median_abs_advantage_step_correlation": median("advantage_step_correlation", abs)}


def drift(lines, first, last, metric):
    """Whether a reference's level depends on the flow time (descriptive): its endpoint over the
    first episodes as many as the window holds against the window itself, with the flow times of
    each. The references run the same episodes as the learners from the same developed flow, but
    the learners' episodes last other times, so their windows fall at other flow times."""
    n = last - first + 1
    early, late = window(lines, 1, n), window(lines, first, last)
    if early is None or late is None:
        return None
    a, b = endpoint(lines, 1, n, metric), endpoint(lines, first, last, metric)
    return {"early_episodes": [1, n], "early": a, "early_t": [early[0]["t_start"],
                                                               early[-1]["t_end"]],
            "late_episodes": [first, last], "late": b, "late_t": [late[0]["t_start"],
                                                                  late[-1]["t_end"]],
            "difference": b - a}


def repository_path(path):
    """PATH relative to the repository when it lies inside it: the summary is committed, and an
    absolute path would name one machine's checkout."""
    repository = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    full = os.path.abspath(path)
    return os.path.relpath(full, repository) if full.startswith(repository + os.sep) else full


def campaign(out, first, last, metric="cd", references=None):
    runs, curves = [], {}
    key = f"endpoint_{metric}"
    logs = sorted(glob.glob(os.path.join(out, "*-seed*", "log.jsonl")))
    if references is not None:
        logs = [l for l in logs if not os.path.basename(os.path.dirname(l)).startswith(REFERENCES)]
        logs += sorted(l for l in glob.glob(os.path.join(references, "*-seed*", "log.jsonl"))
                       if os.path.basename(os.path.dirname(l)).startswith(REFERENCES))
    drifts = []
    for log in logs:
        lines = read_log(log)
        if not lines:
            continue
        encoder, seed = lines[0]["encoder"], lines[0]["seed"]
        if encoder == "stationary":
            drifts.append({"seed": seed, **(drift(lines, first, last, metric) or {})})
        runs.append({"encoder": encoder, "seed": seed, "episodes": len(lines),
                     "actions_per_episode": len(lines[0]["actions"]),
                     key: endpoint(lines, first, last, metric),
                     f"per_action_{metric}": per_action(lines, first, last, metric),
                     "mean_abs_target_y": centreline_distance(lines, first, last),
                     "learning": learning_health(lines),
                     "dir": os.path.dirname(log)})
        curves.setdefault(encoder, []).append([episode_value(l, metric)[0] for l in lines])
    by = by_encoder(runs, key)
    stationary = float(np.mean(by["stationary"])) if by.get("stationary") else None
    random_cd = float(np.mean(by["random"])) if by.get("random") else None
    arms = {e: {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1 else None,
                "n": len(v)} for e, v in by.items()}
    tests = {}
    if by.get("pretrained") and by.get("baseline"):
        tests["pretrained_vs_baseline"] = {
            "p": permutation_p(by["pretrained"], by["baseline"]),
            "p_min": exact_p_floor(math.comb(len(by["pretrained"]) + len(by["baseline"]),
                                             len(by["pretrained"]))),
            "difference": arms["pretrained"]["mean"] - arms["baseline"]["mean"],
            "ci95": welch_interval(by["pretrained"], by["baseline"])}
    for arm in ("pretrained", "baseline"):
        if by.get(arm):
            tests[f"{arm}_vs_stationary"] = against_reference(by[arm], stationary)
            tests[f"{arm}_vs_random"] = against_reference(by[arm], random_cd)
    # Secondary, descriptive: the per-action mean, what the reward optimises.
    secondary = by_encoder(runs, f"per_action_{metric}")
    per_action_summary = {
        "definition": f"mean of the reward part {reward_part(metric)} over the actions of these "
                      "episodes, each action alike (what the reward optimises; secondary)",
        "arms": {e: float(np.mean(v)) for e, v in secondary.items()},
        "pretrained_vs_baseline_p": permutation_p(secondary.get("pretrained", []),
                                                  secondary.get("baseline", []))}
    summary = {"task": task_row(runs, key, metric, tests),
               "endpoint": {"first_episode": first, "last_episode": last, "metric": metric,
                            "definition": f"time-weighted {METRICS[metric]} over these episodes"},
               "runs": [{k: v for k, v in r.items() if k != "dir"} for r in runs],
               "references": {f"stationary_{metric}": stationary, f"random_{metric}": random_cd,
                              "from": repository_path(references or out), "stationary_drift": drifts},
               "arms": arms, "tests": tests, "per_action": per_action_summary}
    return summary, curves


def task_row(runs, key, metric, tests):
    """Issue 26's row of this RL task: the arms' mean endpoints, ratio = baseline / pretrained
    (> 1: the pretrained arm ends lower, i.e. better, as every metric here is a cost) as
    exp(mean log ratio) over the seeds both arms finished (paired by seed: the same
    initialisation of the heads and the same action noise), its 95% t interval, and the exact
    permutation p of pretrained vs baseline."""
    endpoints = {e: {r["seed"]: r[key] for r in runs if r["encoder"] == e and r[key] is not None}
                 for e in ("pretrained", "baseline")}
    seeds = sorted(set(endpoints["pretrained"]) & set(endpoints["baseline"]))
    row = {"name": f"rl: {metric}", "kind": "rl", "metric": f"time-weighted {METRICS[metric]}",
           "seeds": seeds, "pretrained": None, "baseline": None, "ratio": None, "ci95": None,
           "p": tests.get("pretrained_vs_baseline", {}).get("p")}
    if not seeds:
        return row
    d = np.array([math.log(endpoints["baseline"][k] / endpoints["pretrained"][k]) for k in seeds])
    row.update(pretrained=float(np.mean([endpoints["pretrained"][k] for k in seeds])),
               baseline=float(np.mean([endpoints["baseline"][k] for k in seeds])),
               ratio=math.exp(float(d.mean())))
    if len(seeds) >= 2 and d.std() > 0:
        ci = stats.ttest_1samp(d, 0.0).confidence_interval(0.95)
        row["ci95"] = [math.exp(ci.low), math.exp(ci.high)]
    return row


def plot(curves, summary, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    colours = {"pretrained": "tab:blue", "baseline": "tab:orange"}
    for encoder in ("pretrained", "baseline"):
        if encoder not in curves:
            continue
        n = min(len(c) for c in curves[encoder])
        data = np.array([c[:n] for c in curves[encoder]])
        episodes = np.arange(1, n + 1)
        mean, std = data.mean(axis=0), data.std(axis=0, ddof=1) if len(data) > 1 else 0 * data[0]
        ax.plot(episodes, mean, color=colours[encoder], label=f"{encoder} (n = {len(data)})")
        ax.fill_between(episodes, mean - std, mean + std, color=colours[encoder], alpha=0.25)
    e = summary["endpoint"]
    refs = summary["references"]
    if refs[f"random_{e['metric']}"] is not None:
        ax.axhline(refs[f"random_{e['metric']}"], color="grey", linestyle="--", label="random")
    if refs[f"stationary_{e['metric']}"] is not None:
        ax.axhline(refs[f"stationary_{e['metric']}"], color="black", linestyle=":",
                   label="stationary")
    ax.axvspan(e["first_episode"], e["last_episode"], color="0.9", zorder=0)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"{METRICS[e['metric']]}, episode mean")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out")
    parser.add_argument("--first", type=int, default=81)
    parser.add_argument("--last", type=int, default=100)
    parser.add_argument("--metric", default="cd", choices=sorted(METRICS),
                        help="the endpoint's quantity: the episode's mean Cd or a reward part")
    parser.add_argument("--references", default=None,
                        help="take the stationary and random runs from this folder instead")
    parser.add_argument("--json", default=None, help="default OUT/summary-campaign.json")
    parser.add_argument("--figure", default=None, help="default OUT/campaign.png")
    args = parser.parse_args()
    summary, curves = campaign(args.out, args.first, args.last, args.metric, args.references)
    path = args.json or os.path.join(args.out, "summary-campaign.json")
    with open(path, "w") as f:
        json.dump(summary, f, indent=1)
    plot(curves, summary, args.figure or os.path.join(args.out, "campaign.png"))
    for r in summary["runs"]:
        cd = r[f"endpoint_{args.metric}"]
        health, constant = r["learning"], ""
        if health and health["constant_value_updates"]:
            constant = (f"; critic constant in {health['constant_value_updates']} of "
                        f"{health['updates']} updates, the last from episode "
                        f"{health['constant_value_from_episode'] or '-'} on")
        print(f"{r['encoder']:>10} seed {r['seed']}: {r['episodes']} episodes, endpoint "
              f"{'-' if cd is None else f'{cd:.4f}'}{constant}")
    for name, t in summary["tests"].items():
        print(f"{name}: p = {t['p']}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
