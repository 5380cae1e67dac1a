#!/usr/bin/python3
"""The RL campaign's result from a `driver rl --out OUT` folder (issue 22): endpoints, references,
exact permutation tests, the learning-curve figure, and OUT/summary-campaign.json.

    tools/rl_campaign.py OUT [--first 81 --last 100] [--json FILE] [--figure FILE.png]

The endpoint of a run is its time-weighted mean agent Cd over episodes FIRST..LAST (fixed before
the runs: the paper's last fifth), i.e. the mean over every sample of those episodes (samples
are evenly spaced in time, so an episode weighs by its duration). References: `stationary` (held
on the centreline) and `random` (uniform random actions) runs in the same OUT, over the same
episodes of the same developed flow. Tests (scipy.stats.permutation_test, exact):
  pretrained_vs_baseline   two-sided, difference of the mean endpoints, every split of the
                           pooled runs (C(10, 5) = 252 for 5 + 5)
  <arm>_vs_stationary      two-sided sign-flip test of endpoint - stationary (2^n flips)
  <arm>_vs_random          the same against the mean random endpoint
The summary holds `runs` (encoder, seed, episodes, actions_per_episode, endpoint_cd),
`references` (stationary_cd, random_cd), `arms` (mean, std, n per encoder) and `tests` (p).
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


def endpoint(lines, first, last):
    """Time-weighted mean Cd of episodes first..last (1-based, inclusive)."""
    chosen = [l for l in lines if first <= l["episode"] <= last]
    if len(chosen) < last - first + 1:
        return None
    weights = [l["t_end"] - l["t_start"] for l in chosen]
    return sum(l["mean_cd"] * w for l, w in zip(chosen, weights)) / sum(weights)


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


def sign_flip_p(values, reference):
    """Exact two-sided p that the values' mean differs from `reference` (every sign flip)."""
    if len(values) < 2 or reference is None:
        return None
    d = np.asarray(values) - reference
    result = stats.permutation_test((d,), lambda x, axis=-1: np.mean(x, axis=axis),
                                    permutation_type="samples", alternative="two-sided",
                                    n_resamples=np.inf, vectorized=True)
    return float(result.pvalue)


def campaign(out, first, last):
    runs, curves = [], {}
    for log in sorted(glob.glob(os.path.join(out, "*-seed*", "log.jsonl"))):
        lines = read_log(log)
        if not lines:
            continue
        encoder, seed = lines[0]["encoder"], lines[0]["seed"]
        runs.append({"encoder": encoder, "seed": seed, "episodes": len(lines),
                     "actions_per_episode": len(lines[0]["actions"]),
                     "endpoint_cd": endpoint(lines, first, last), "dir": os.path.dirname(log)})
        curves.setdefault(encoder, []).append([l["mean_cd"] for l in lines])
    by = {}
    for r in runs:
        if r["endpoint_cd"] is not None:
            by.setdefault(r["encoder"], []).append(r["endpoint_cd"])
    stationary = float(np.mean(by["stationary"])) if by.get("stationary") else None
    random_cd = float(np.mean(by["random"])) if by.get("random") else None
    arms = {e: {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1 else None,
                "n": len(v)} for e, v in by.items()}
    tests = {}
    if by.get("pretrained") and by.get("baseline"):
        tests["pretrained_vs_baseline"] = {"p": permutation_p(by["pretrained"], by["baseline"]),
                                           "difference": arms["pretrained"]["mean"] -
                                           arms["baseline"]["mean"]}
    for arm in ("pretrained", "baseline"):
        if by.get(arm):
            tests[f"{arm}_vs_stationary"] = {"p": sign_flip_p(by[arm], stationary)}
            tests[f"{arm}_vs_random"] = {"p": sign_flip_p(by[arm], random_cd)}
    summary = {"endpoint": {"first_episode": first, "last_episode": last,
                            "definition": "time-weighted mean agent Cd over these episodes"},
               "runs": [{k: v for k, v in r.items() if k != "dir"} for r in runs],
               "references": {"stationary_cd": stationary, "random_cd": random_cd},
               "arms": arms, "tests": tests}
    return summary, curves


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
    refs = summary["references"]
    if refs["random_cd"] is not None:
        ax.axhline(refs["random_cd"], color="grey", linestyle="--", label="random")
    if refs["stationary_cd"] is not None:
        ax.axhline(refs["stationary_cd"], color="black", linestyle=":", label="stationary")
    e = summary["endpoint"]
    ax.axvspan(e["first_episode"], e["last_episode"], color="0.9", zorder=0)
    ax.set_xlabel("episode")
    ax.set_ylabel("mean agent Cd of the episode")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out")
    parser.add_argument("--first", type=int, default=81)
    parser.add_argument("--last", type=int, default=100)
    parser.add_argument("--json", default=None, help="default OUT/summary-campaign.json")
    parser.add_argument("--figure", default=None, help="default OUT/campaign.png")
    args = parser.parse_args()
    summary, curves = campaign(args.out, args.first, args.last)
    path = args.json or os.path.join(args.out, "summary-campaign.json")
    with open(path, "w") as f:
        json.dump(summary, f, indent=1)
    plot(curves, summary, args.figure or os.path.join(args.out, "campaign.png"))
    for r in summary["runs"]:
        cd = r["endpoint_cd"]
        print(f"{r['encoder']:>10} seed {r['seed']}: {r['episodes']} episodes, endpoint "
              f"{'-' if cd is None else f'{cd:.4f}'}")
    for name, t in summary["tests"].items():
        print(f"{name}: p = {t['p']}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
