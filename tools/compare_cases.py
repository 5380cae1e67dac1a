#!/usr/bin/python3
"""Mean Cd and max |Cl| of two case folders' tapped cylinder over the same windows, sample by
sample: a numerical change (scheme, time step) run on from one case's state is compared with the
unchanged case without either one's window choice in between.

    tools/compare_cases.py REFERENCE_CASE CHANGED_CASE --from 50 --period 3.0317685

Windows are (from, from + k period] for k = 1, 2, ... up to the last sample both cases have, and
each period alone; use the forcing period (1 / inline frequency) or the lift period, so that the
large in-line swing of Cd averages out. Samples come from postProcessing/agentTaps/*/samples.dat;
a restart's samples replace those the earlier run wrote after its start time, as in the driver.
"""
import argparse
from pathlib import Path


def load_samples(case):
    """{time (rounded to the 0.1 sample grid): (Cd, Cl)} of the agent (tapped) cylinder."""
    root = Path(case) / "postProcessing" / "agentTaps"
    starts = sorted((float(p.name), p) for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    if not starts:
        raise SystemExit(f"compare_cases: {root}: no sample folders (has the case run?)")
    samples = {}
    for start, folder in starts:
        for t in [t for t in samples if t > start + 1e-9]:
            del samples[t]  # the restart from `start` replaces what an earlier run wrote after it
        for line in open(folder / "samples.dat"):
            if line.startswith("#"):
                continue
            fields = line.split()
            samples[round(float(fields[0]), 1)] = (float(fields[3]), float(fields[4]))
    return samples


def window_stats(a, b, lo, hi):
    """Samples both cases have in (lo, hi]: count, mean Cd of each, max |Cl| of each."""
    times = [t for t in a if lo < t <= hi + 1e-9 and t in b]
    mean = lambda s: sum(s[t][0] for t in times) / len(times)  # noqa: E731
    peak = lambda s: max(abs(s[t][1]) for t in times)  # noqa: E731
    return len(times), mean(a), mean(b), peak(a), peak(b)


def print_window(a, b, lo, hi, label):
    n, cda, cdb, cla, clb = window_stats(a, b, lo, hi)
    print(f"({lo:7.2f}, {hi:7.2f}]{label:16s} {n:4d}  {cda:.4f}  {cdb:.4f}  "
          f"{100 * (cdb / cda - 1):+.2f}%   {cla:.3f}  {clb:.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("reference")
    parser.add_argument("changed")
    parser.add_argument("--from", dest="start", type=float, required=True, help="window start")
    parser.add_argument("--period", type=float, required=True, help="window step (> 0)")
    args = parser.parse_args()
    if not args.period > 0:
        raise SystemExit(f"compare_cases: --period = {args.period} must be > 0")
    a, b = load_samples(args.reference), load_samples(args.changed)
    last = min(max(a), max(b))
    print(f"reference {args.reference}\nchanged   {args.changed}\ncommon last sample t = {last}")
    print("window                    samples  mean Cd ref  changed   diff    max|Cl| ref  changed")
    k = 1
    while args.start + k * args.period <= last + 1e-9:
        hi = args.start + k * args.period
        print_window(a, b, args.start, hi, "")
        if k > 1:
            print_window(a, b, hi - args.period, hi, "  (period alone)")
        k += 1
    if k == 1:
        raise SystemExit(f"compare_cases: no whole window between --from {args.start} and t = {last}")


if __name__ == "__main__":
    main()
