#!/usr/bin/env bash
# Throughput of `driver rl --envs N` against --envs 1, measured in one run: the same tiny RL
# configuration (1-unit moves on the small mesh) with one environment and with N side by side,
# both from one developed-flow state; prints episodes per wall hour and their ratio, and the
# learner's share of the wall time. Needs N free cores (one serial solver each): do not run it
# beside other solvers or builds.
#   benchmarks/rl_envs_throughput.sh            N=2 EPISODES=8 OUT=runs/bench-rl-envs
set -euo pipefail
cd "$(dirname "$0")/.."
D=build/driver/driver
N=${N:-2}
EPISODES=${EPISODES:-8}
OUT=${OUT:-runs/bench-rl-envs}
rm -rf "$OUT"
mkdir -p "$OUT"
run() {  # $1 envs, $2 out
  $D rl --preset tiny --encoder baseline --episodes "$EPISODES" --envs "$1" --out "$2" --no-plot \
    > "$2.log" 2>&1
}
# The developed state once, then copied: the runs measure episodes only.
$D rl --preset tiny --encoder random --episodes 1 --out "$OUT/envs1" --no-plot > "$OUT/developed.log" 2>&1
rm -rf "$OUT/envs1/random-seed0" "$OUT/envs1/summary.json"
mkdir -p "$OUT/envs$N"
cp -r "$OUT/envs1/developed" "$OUT/envs$N/"
run 1 "$OUT/envs1"
run "$N" "$OUT/envs$N"
/usr/bin/python3 - "$OUT" "$N" "$EPISODES" <<'PY'
import json, sys
out, n, episodes = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def stats(folder):
    s = json.load(open(f"{out}/{folder}/summary.json"))["thisInvocation"]
    return episodes / s["wallSeconds"] * 3600, s["learnerShare"]
t1, l1 = stats("envs1")
tn, ln = stats(f"envs{n}")
print(f"episodes per wall hour: envs 1 {t1:.1f}, envs {n} {tn:.1f}; ratio {tn / t1:.2f}")
print(f"learner share of the wall time: envs 1 {100 * l1:.2f}%, envs {n} {100 * ln:.2f}%")
PY
