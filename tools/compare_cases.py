#!/usr/bin/python3
"""Mean Cd and max |Cl| of two case folders' tapped cylinder over the same windows, sample by
sample: a numerical change (scheme, time step) run on from one case's state is compared with the
unchanged case without either one's window choice in between.

    tools/compare_cases.py REFERENCE_CASE CHANGED_CASE --from 50 --period 3.0317685

Windows are (from, from + k period] for k = 1, 2, ... up to the last sample both cases have, and
each period alone; use the forcing period (1 / inline frequency) or the lift period, so that the
large in-line swing of Cd averages out. Samples come from CASE/samples.h5, which `driver
simulate` and `driver validate` write (docs/formats.md): the driver has already merged the
restarts there, so this script only reads the file.
"""
import argparse
import json
from pathlib import Path

import h5py


def load_samples(case):
    """The agent (tapped) cylinder's samples of a case folder, from CASE/samples.h5:
    ({sample index: (time, Cd, Cl)}, sample interval). The index is round(time / interval), the
    key the driver merges restarts by, so two cases' samples pair up without float comparisons."""
    path = Path(case) / "samples.h5"
    if not path.is_file():
        raise SystemExit(f"compare_cases: {path}: no such file "
                         f"(run `driver simulate --case {case}` first)")
    with h5py.File(path, "r") as f:
        interval = json.loads(f.attrs["manifest"])["config"]["sampleInterval"]
        time, cd, cl = f["time"][:], f["agent_cd"][:], f["agent_cl"][:]
    if len(time) == 0:
        raise SystemExit(f"compare_cases: {path}: no samples")
    samples = {round(t / interval): (float(t), float(c), float(l)) for t, c, l in zip(time, cd, cl)}
    return samples, interval


def window_stats(a, b, lo, hi):
    """Samples both cases have in (lo, hi]: count, mean Cd of each, max |Cl| of each."""
    common = [k for k in a if lo < a[k][0] <= hi + 1e-9 and k in b]
    mean = lambda s: sum(s[k][1] for k in common) / len(common)  # noqa: E731
    peak = lambda s: max(abs(s[k][2]) for k in common)  # noqa: E731
    return len(common), mean(a), mean(b), peak(a), peak(b)


def print_window(a, b, lo, hi, label):
    n, cda, cdb, cla, clb = window_stats(a, b, lo, hi)
    print(f"({lo:7.2f}, {hi:7.2f}]{label:16s} {n:4d}  {cda:.4f}  {cdb:.4f}  "
          f"{100 * (cdb / cda - 1):+.2f}%   {cla:.3f}  {clb:.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("reference")
    parser.add_argument("changed")
    parser.add_argument("--from", dest="start", type=float, required=True, help="window start")
    parser.add_argument("--period", type=float, required=True, help="window step (> 0)")
    args = parser.parse_args()
    if not args.period > 0:
        raise SystemExit(f"compare_cases: --period = {args.period} must be > 0")
    (a, interval_a), (b, interval_b) = load_samples(args.reference), load_samples(args.changed)
    if interval_a != interval_b:
        # Sample k of one case would not be at the time of sample k of the other.
        raise SystemExit(f"compare_cases: sample intervals differ ({interval_a} in "
                         f"{args.reference}, {interval_b} in {args.changed})")
    last = min(a[max(a)][0], b[max(b)][0])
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
        raise SystemExit(f"compare_cases: no whole window between --from {args.start} "
                         f"and t = {last}")


if __name__ == "__main__":
    main()
