#!/usr/bin/env python3
"""Run an rl campaign's runs on a fixed number of cores, each core taking the next run as it frees.

    tools/rl_queue.py --driver BIN --out OUT --workers 2 \\
        --plan pretrained:5 baseline:5 random:3 stationary:1 \\
        --weights pretrained=W baseline=W random=W0 stationary=W0 -- --preset paperSmall --no-plot

Each run (an encoder and a seed, seeds 0 .. N-1 of `--plan ENCODER:N`) is one `BIN rl ... --out
OUT --resume --encoder E --seed S --repeats 1` (the arguments after `--` are passed to every one),
so a run goes on from its checkpoint when it has one. Why not one `--repeats N` process per
encoder: the arms differ in length (on paperSmall a baseline episode is ~60 simulated units, a
pretrained one ~33), so with one process an arm, a core idles once its arm ends while the other
arm goes on for days. Here a free core takes, of the runs not finished and not running:
1. a run already begun (so that few runs stand half done);
2. else a learner's run (pretrained, baseline), lowest seed first: were the campaign cut short,
   the arms would have the same seeds finished, and the primary test, pretrained vs baseline,
   could be read on them;
3. else a reference's run (random, stationary).
Within each, the run with most simulated time left goes first (longest first, so that the
campaign ends soonest), estimated as its episodes left times its arm's mean units per episode so
far (an arm with none yet counts as the slowest arm). A greedy simulation of two cores over
rl-paperSmall's estimated run lengths after session 22 (not a measurement) gave this order the
same end as longest-first alone (~58 h of both cores), with the learners finished ~8 h sooner.

A run is the same whichever process makes it: the driver seeds a run by its own seed only (seed
S of `--seed 0 --repeats 5` equals `--seed S --repeats 1`: checked on the frozen d4eb9d9 driver,
logs, trajectories and policy equal). A run begun by `--seed B --repeats K` records B as its
config's seed, and its checkpoint only resumes with the same config: such a run is resumed as
`--seed B --repeats S-B+1`, once the runs B .. S-1 before it are finished (the driver passes
over a finished run at once).

The drivers write to this process's stdout (the campaign log); this process adds a line when it
starts or ends a run. Stopping it (SIGTERM) leaves the drivers running: `tools/campaign.sh
finish` stops each right after its next episode, `stop` at once.
"""
import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rl_campaign import REFERENCES  # noqa: E402  (the encoders that do not learn)
from rl_progress import parse_plan, read_episodes  # noqa: E402


def say(text):
    print(f"rl_queue: {text}", flush=True)


class Run:
    def __init__(self, out, encoder, seed, episodes):
        self.encoder, self.seed, self.episodes = encoder, seed, episodes
        self.dir = out / f"{encoder}-seed{seed}"
        self._read = (None, None)  # (checkpoint's stat, (episodes done, config's seed))

    def name(self):
        return self.dir.name

    def _checkpoint(self):
        """(episodes done, the seed its config records), from checkpoint.json; parsed again only
        when the file changed (it holds the networks: a few MB)."""
        path = self.dir / "checkpoint.json"
        try:
            stat = path.stat()
        except FileNotFoundError:
            return 0, self.seed
        key = (stat.st_mtime_ns, stat.st_size)
        if self._read[0] != key:
            j = json.loads(path.read_text())
            self._read = (key, (j["episodes_done"], j["config"]["seed"]))
        return self._read[1]

    def done(self):
        """Episodes its checkpoint holds (0 before its first)."""
        return self._checkpoint()[0]

    def finished(self):
        return self.done() >= self.episodes

    def first_seed(self):
        """The seed its config records (the --seed it was begun with): it resumes only with it."""
        return self._checkpoint()[1]


def parse_pairs(items, separator, what):
    pairs = []
    for item in items:
        key, sep, value = item.partition(separator)
        if not key or not sep or not value:
            sys.exit(f"rl_queue: {what} entry '{item}': expected KEY{separator}VALUE")
        pairs.append((key, value))
    return pairs


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--driver", required=True, help="the frozen driver executable")
    parser.add_argument("--out", type=Path, required=True, help="the `driver rl --out` folder")
    parser.add_argument("--workers", type=int, default=2, help="runs side by side (one a core)")
    parser.add_argument("--plan", nargs="+", required=True, metavar="ENCODER:RUNS")
    parser.add_argument("--weights", nargs="*", default=[], metavar="ENCODER=FILE",
                        help="the --weights of each encoder's runs")
    parser.add_argument("--episodes", type=int, required=True,
                        help="episodes of a run (passed to every driver, so both agree)")
    parser.add_argument("--dry-run", action="store_true",
                        help="print each run's state and command, in the order they would be "
                             "taken now, and start nothing")
    parser.add_argument("driver_args", nargs="*", help="after --: passed to every `driver rl`")
    args = parser.parse_args()
    if args.workers < 1:
        sys.exit(f"rl_queue: --workers {args.workers}: must be at least 1")
    weights = dict(parse_pairs(args.weights, "=", "--weights"))
    runs = []
    for encoder, count in parse_plan(args.plan, "rl_queue"):
        runs += [Run(args.out, encoder, seed, args.episodes) for seed in range(count)]
    by_name = {r.name(): r for r in runs}

    def units_per_episode(encoder):
        logged = [u for r in runs if r.encoder == encoder for u, _ in read_episodes(r.dir)]
        return sum(logged) / len(logged) if logged else None

    def runnable(run):
        base = run.first_seed()
        return all(by_name.get(f"{run.encoder}-seed{s}") and
                   by_name[f"{run.encoder}-seed{s}"].finished() for s in range(base, run.seed))

    lock = threading.Lock()
    running, failed = set(), set()

    def pick():
        """The runnable run to take next (begun; learners by seed; references; longest first
        within each); "wait"
        when the only ones left wait for a run in progress; None when nothing is left to take.
        Called under the lock."""
        rates = {e: units_per_episode(e) for e in {r.encoder for r in runs}}
        slowest = max([v for v in rates.values() if v is not None], default=1.0)
        open_runs = [r for r in runs if r.name() not in running | failed and not r.finished()]
        candidates = [r for r in open_runs if runnable(r)]
        if not candidates:
            return "wait" if open_runs and running else None
        def priority(r):
            learner = r.encoder not in REFERENCES
            left = (r.episodes - r.done()) * (rates[r.encoder] or slowest)
            return (r.done() > 0, learner, -r.seed if learner else 0, left, -runs.index(r))
        return max(candidates, key=priority)

    def command(run):
        base = run.first_seed()
        cmd = [args.driver, "rl", *args.driver_args, "--out", str(args.out), "--resume",
               "--episodes", str(run.episodes), "--encoder", run.encoder, "--seed", str(base),
               "--repeats", str(run.seed - base + 1)]
        if run.encoder in weights:
            cmd += ["--weights", weights[run.encoder]]
        return cmd

    def worker(number):
        while True:
            with lock:
                run = pick()
                if run is not None and run != "wait":
                    running.add(run.name())
                    # (said under the lock: the log lists the runs in the order they were taken)
                    say(f"core {number}: {run.name()} from episode {run.done()} of {run.episodes}")
            if run is None:
                return
            if run == "wait":
                time.sleep(10)
                continue
            status = subprocess.call(command(run))
            with lock:
                running.discard(run.name())
                if status < 0:
                    # Killed by a signal: the campaign is being stopped; start nothing more here.
                    say(f"core {number}: {run.name()} stopped by signal {-status} after episode "
                        f"{run.done()}; this core takes no further run")
                    failed.add(run.name())
                    return
                if status != 0 or not run.finished():
                    failed.add(run.name())
                    say(f"core {number}: {run.name()} ended with status {status} after episode "
                        f"{run.done()}: not taken again by this queue")
                else:
                    say(f"core {number}: {run.name()} finished")

    if args.dry_run:
        while (run := pick()) not in (None, "wait"):
            print(f"{run.name()}: episode {run.done()} of {run.episodes}: {' '.join(command(run))}")
            running.add(run.name())
        for run in runs:
            if run.finished():
                print(f"{run.name()}: finished")
            elif run.name() not in running:
                print(f"{run.name()}: waits for a run before it to finish")
        return

    say(f"started: {len(runs)} runs on {args.workers} cores, "
        f"{sum(r.finished() for r in runs)} finished")
    threads = [threading.Thread(target=worker, args=(k + 1,)) for k in range(args.workers)]
    for t in threads:
        t.start()
        time.sleep(1)  # the drivers' start-up messages in order
    for t in threads:
        t.join()
    left = [r.name() for r in runs if not r.finished()]
    if left:
        say(f"not finished: {', '.join(left)}")
        sys.exit(1)
    say("every run finished")


if __name__ == "__main__":
    main()
