#!/usr/bin/env bash
# Benchmark of the fluid environment (not a test): prints ratios measured in one run.
#
#  1. Coupling overhead: wall time of the small two-cylinder case with our pressureTaps sampling
#     and commandedMotion, divided by the same case with OpenFOAM's built-in
#     oscillatingLinearMotion on the agent and no sampling. Goal <= 1.02. The two variants run
#     alternately (A B A B ...) on one core so that machine noise hits both alike.
# The cost per preset (serial, np 2, both overset methods) is benchmarks/solver_cost.sh.
#
# Usage: benchmarks/coupling_overhead.sh [WORK_DIR]
#   env UNITS (simulated units per overhead run, default 10), REPEATS (default 3)
# Nothing else should run on the machine meanwhile (one core is used).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
driver="${PERCEPTFOAM_BUILD_DIR:-$root/build}/driver/driver"
work="${1:-$root/runs/bench-coupling}"; shift || true
units="${UNITS:-10}"; repeats="${REPEATS:-3}"
mkdir -p "$work"

# Wall seconds of a command (start-up and mesh reading included).
wall_of() { local t0; t0=$(date +%s.%N); "$@"; echo "$(date +%s.%N) - $t0" | bc -l; }
# Runs the solver in a case with the case's runtime environment, output to a log in the case.
solve_in() { (cd "$1" && . ./caseEnvironment && overPimpleDyMFoam > "${2:-log.solver}" 2>&1); }

# ---- 1. coupling overhead -------------------------------------------------------------------
cat > "$work/overhead.json" <<EOD
{ "endTime": $units, "writeInterval": $units,
  "agent": { "commands": [[1, 3, 0.5], [3, 5, -0.5], [5, 7, 0.5], [7, 9, 0]] } }
EOD
"$driver" gen-case --config "$work/overhead.json" --out "$work/ours" --force >/dev/null
(cd "$work/ours" && ./Allrun mesh >/dev/null)
rm -rf "$work/builtin" && cp -r "$work/ours" "$work/builtin"
# Built-in variant: no pressureTaps, agent on oscillatingLinearMotion with the same amplitude.
/usr/bin/python3 - "$work/builtin" <<'EOD'
import re, sys
case = sys.argv[1]
cd = open(f"{case}/system/controlDict").read()
cd = re.sub(r"functions\s*\{.*\n\}\n", "functions {}\n", cd, flags=re.S)
open(f"{case}/system/controlDict", "w").write(cd)
dm = open(f"{case}/constant/dynamicMeshDict").read()
dm = re.sub(r"agentZone\s*\{[^}]*\}", """agentZone
    {
        solidBodyMotionFunction oscillatingLinearMotion;
        amplitude (0 0.5 0);
        omega 1.5708;
    }""", dm, flags=re.S)
dm = re.sub(r"obstacleZone\s*\{[^}]*\}", """obstacleZone
    {
        solidBodyMotionFunction oscillatingLinearMotion;
        amplitude (0 0.15 0);
        omega 0.5236;
    }""", dm, flags=re.S)
open(f"{case}/constant/dynamicMeshDict", "w").write(dm)
EOD
run_variant() {
  (cd "$1" && rm -rf [1-9]* 0.[0-9]* postProcessing log.solver)
  wall_of solve_in "$1"
}
ours_total=0; builtin_total=0
for i in $(seq "$repeats"); do
  o=$(run_variant "$work/ours"); b=$(run_variant "$work/builtin")
  printf "overhead run %s: ours %.2f s, built-in %.2f s (wall, %s units)\n" "$i" "$o" "$b" "$units"
  ours_total=$(echo "$ours_total + $o" | bc -l); builtin_total=$(echo "$builtin_total + $b" | bc -l)
done
ratio=$(echo "$ours_total / $builtin_total" | bc -l)
printf "coupling overhead (ours / built-in, %s repeats of %s units): %.3f (goal <= 1.02)\n" \
  "$repeats" "$units" "$ratio"
