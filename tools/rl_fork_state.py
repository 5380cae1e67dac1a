#!/usr/bin/python3
"""A developed-flow state for `driver rl` made from where another run stopped:

    tools/rl_fork_state.py RUN OUT

RUN is a run folder of `driver rl` (OUT_OF_THAT_RUN/ARM-seedS, with checkpoint.json and env0/);
OUT is a new output folder. This writes OUT/developed/, in the form `driver rl` makes after its
developed flow (developed.json and case/), from RUN's last checkpoint: its flow time, agent y and
pressure window, and env0's case with only that time's folder. A run started with `--out OUT`
then continues the flow RUN left, not the flow at the end of the development: for instance a
stationary arm that holds the agent where a learner left it (docs/rl.md, "The gap to
stationary"). The developed-flow key (mesh, Re, developTime, window) is RUN's sibling
developed/developed.json's, so `driver rl` takes the state only with RUN's configuration.
Standard library only.
"""
import argparse
import json
import os
import shutil
import sys


def fail(message):
    sys.exit("rl_fork_state: " + message)


def read_json(path, what):
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        fail(f"{path}: missing ({what})")
    except json.JSONDecodeError as e:
        fail(f"{path}: not JSON ({e})")


def time_folder(case, time):
    """The name of the time folder of CASE that holds TIME (OpenFOAM writes 1615.5, 1.6e+03...)."""
    for name in os.listdir(case):
        try:
            if abs(float(name) - time) < 1e-6 and os.path.isdir(os.path.join(case, name)):
                return name
        except ValueError:
            continue
    fail(f"{case}: no time folder for the checkpoint's t = {time}")


def fork(run, out):
    checkpoint = read_json(os.path.join(run, "checkpoint.json"), "the run's last checkpoint")
    envs = checkpoint.get("envs")
    if not envs:
        fail(f"{run}/checkpoint.json: field 'envs' is empty (a run with at least one environment)")
    if len(envs) != 1:
        fail(f"{run}/checkpoint.json: {len(envs)} environments; this forks runs of one (env0)")
    env = envs[0]
    for field in ("time", "agentY", "frames"):
        if field not in env:
            fail(f"{run}/checkpoint.json: envs[0] has no '{field}'")
    sibling = os.path.join(os.path.dirname(os.path.abspath(run)), "developed", "developed.json")
    key = read_json(sibling, "the developed flow RUN started from, for its key")["key"]

    case = os.path.join(run, "env0")
    if not os.path.isdir(case):
        fail(f"{case}: missing (the run's environment case)")
    kept = time_folder(case, env["time"])
    developed = os.path.join(out, "developed")
    if os.path.exists(developed):
        fail(f"{developed}: exists already (give a new OUT)")
    os.makedirs(developed)

    def drop(folder, names):
        # Other time folders (the restart point is the checkpoint's) and the run's lock files
        # (the lock, a taker's record of it).
        dropped = {name for name in names if name.startswith(".perceptfoam.lock")}
        if folder == case:
            for name in names:
                try:
                    float(name)
                except ValueError:
                    continue
                if name not in ("0", kept):
                    dropped.add(name)
        return dropped & set(names)

    shutil.copytree(case, os.path.join(developed, "case"), symlinks=True, ignore=drop)
    state = {"key": key, "time": env["time"], "agentY": env["agentY"], "frames": env["frames"]}
    with open(os.path.join(developed, "developed.json"), "w") as f:
        json.dump(state, f)
    print(f"rl_fork_state: {developed} holds {run} at t = {env['time']}"
          f" (agent y = {env['agentY']})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", help="a run folder of driver rl (ARM-seedS)")
    parser.add_argument("out", help="a new output folder for driver rl --out")
    args = parser.parse_args()
    fork(args.run, args.out)


if __name__ == "__main__":
    main()
