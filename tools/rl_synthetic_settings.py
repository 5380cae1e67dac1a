#!/usr/bin/python3
"""PPO settings compared on the synthetic wake at the paper's budget, where the answer is known.

    tools/rl_synthetic_settings.py run OUT --driver BIN [--seeds 5] [CONFIG.json ...]
    tools/rl_synthetic_settings.py summarise OUT --json SUMMARY.json

`run` makes, for each config (default: every file of tools/plans/ppo-trust-region/), `driver rl
--environment synthetic --preset paperSmall --config CONFIG --encoder baseline --repeats SEEDS
--out OUT/<config name>` (resumable: --resume). `summarise` reads each setting's runs: the
endpoint (mean Cd of episodes 81-100, against the state-blind optimum 0.365625 and the
state-aware 0.35 of driver/fluid/synthetic_environment.hpp), how closely the chosen distance
follows the wake (wake_correlation), and what the updates did (the largest approx KL and the
median over episodes 81-100, the share of updates the KL guard stopped, the median
explained variance of the critic, the median |correlation| of the advantages with the step).
"""
import argparse
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PLANS = ROOT / "tools" / "plans" / "ppo-trust-region"
STATE_BLIND = 0.35 + 0.5 * 0.25 ** 2 / 2


def read_log(path):
    return [json.loads(t) for t in Path(path).read_text().splitlines() if t.strip()]


def wake_correlation(log):
    """Over episodes 81-100: the correlation of the distance chosen with the wake phase's best
    distance 0.65 + 0.25 cos(1.3 t_start) (the synthetic wake's landscape)."""
    chosen, best = [], []
    for line in log[80:100]:
        for a in line["actions"]:
            chosen.append(abs(a["y_target"]))
            best.append(0.65 + 0.25 * math.cos(1.3 * a["t_start"]))
    return statistics.correlation(chosen, best)


def summarise_setting(folder):
    runs = []
    for log_path in sorted(Path(folder).glob("baseline-seed*/log.jsonl")):
        log = read_log(log_path)
        if len(log) < 100:
            continue
        endpoint = statistics.mean(l["mean_cd"] for l in log[80:100])
        runs.append({"run": log_path.parent.name, "endpoint": endpoint,
                     "beats_state_blind": endpoint < STATE_BLIND,
                     "wake_correlation_81_100": wake_correlation(log),
                     "max_approx_kl": max(l["approx_kl"] for l in log),
                     "median_approx_kl_81_100": statistics.median(l["approx_kl"] for l in log[80:]),
                     "kl_stopped_share": statistics.mean(float(l.get("kl_stopped", False)) for l in log),
                     "median_explained_variance": statistics.median(l["explained_variance"] for l in log),
                     "median_abs_advantage_step_correlation": statistics.median(
                         abs(l["advantage_step_correlation"]) for l in log)})
    if not runs:
        return None
    config = json.loads((Path(folder) / "config.json").read_text())
    return {"setting": Path(folder).name, "config": config, "runs": runs,
            "mean_endpoint": statistics.mean(r["endpoint"] for r in runs),
            "beat_state_blind": sum(r["beats_state_blind"] for r in runs),
            "max_approx_kl": max(r["max_approx_kl"] for r in runs),
            "median_wake_correlation": statistics.median(r["wake_correlation_81_100"] for r in runs),
            "median_late_approx_kl": statistics.median(r["median_approx_kl_81_100"] for r in runs),
            "median_explained_variance": statistics.median(r["median_explained_variance"] for r in runs),
            "median_abs_advantage_step_correlation": statistics.median(
                r["median_abs_advantage_step_correlation"] for r in runs)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=["run", "summarise"])
    parser.add_argument("out")
    parser.add_argument("configs", nargs="*")
    parser.add_argument("--driver")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--json")
    args = parser.parse_args()
    out = Path(args.out)
    if args.action == "run":
        if not args.driver:
            parser.error("run needs --driver BIN")
        configs = [Path(c) for c in args.configs] or sorted(PLANS.glob("*.json"))
        for config in configs:
            folder = out / config.stem
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "config.json").write_text(config.read_text())
            print(f"rl_synthetic_settings: {config.stem}", flush=True)
            subprocess.run([args.driver, "rl", "--environment", "synthetic", "--preset", "paperSmall",
                            "--config", str(config), "--encoder", "baseline", "--repeats",
                            str(args.seeds), "--out", str(folder), "--resume", "--no-plot"],
                           check=True)
        return
    settings = [s for s in (summarise_setting(f) for f in sorted(out.iterdir()) if f.is_dir()) if s]
    if not settings:
        sys.exit(f"rl_synthetic_settings: no finished setting under {out}")
    for s in settings:
        print(f"{s['setting']}: endpoint {s['mean_endpoint']:.4f} ({s['beat_state_blind']} of "
              f"{len(s['runs'])} below the state-blind {STATE_BLIND:.4f}), largest KL "
              f"{s['max_approx_kl']:.3f} (late median {s['median_late_approx_kl']:.3f}), wake "
              f"correlation {s['median_wake_correlation']:.2f}, explained variance {s['median_explained_variance']:.2f}, "
              f"|adv-step corr| {s['median_abs_advantage_step_correlation']:.2f}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"state_blind_optimum": STATE_BLIND,
                                               "state_aware_optimum": 0.35,
                                               "settings": settings}, indent=1) + "\n")


if __name__ == "__main__":
    main()
