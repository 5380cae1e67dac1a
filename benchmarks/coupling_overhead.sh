#!/usr/bin/env bash
# Benchmark of the fluid environment (not a test): prints ratios measured in one run.
#
#  1. Coupling overhead: wall time of the small two-cylinder case with our pressureTaps sampling
#     and commandedMotion, divided by the same case with OpenFOAM's built-in
#     oscillatingLinearMotion on the agent and no sampling. Goal <= 1.02. The two variants run
#     alternately (A B A B ...) on one core so that machine noise hits both alike.
#  2. Wall seconds per simulated time unit for each mesh preset, serial and `mpirun -np 2`.
#
# Usage: benchmarks/coupling_overhead.sh [WORK_DIR] [PRESETS...]
#   env UNITS (simulated units per overhead run, default 10), REPEATS (default 3),
#   STEPS (time steps per preset timing, default 60), SKIP_OVERHEAD=1 (only part 2)
# Nothing else should run on the machine meanwhile (one core is used; np 2 uses both).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
driver="${PERCEPTFOAM_BUILD_DIR:-$root/build}/driver/driver"
work="${1:-$root/runs/bench-coupling}"; shift || true
presets=("$@"); [ ${#presets[@]} -gt 0 ] || presets=(small medium paperCoarse paperFine)
units="${UNITS:-10}"; repeats="${REPEATS:-3}"; steps="${STEPS:-60}"
mkdir -p "$work"
export WM_PROJECT_DIR=/usr/share/openfoam   # for foamDictionary below (cases source their own)

# Wall seconds of a command (start-up and mesh reading included).
wall_of() { local t0; t0=$(date +%s.%N); "$@"; echo "$(date +%s.%N) - $t0" | bc -l; }
# Seconds per simulated unit from a solver log: ExecutionTime between the 10th and the last step.
per_unit() {
  awk -v dt="$2" '/^ExecutionTime/{n++; if (n==10) a=$3; b=$3} END{if (n>10) printf "%.4f", (b-a)/((n-10)*dt); else print 0}' "$1"
}
# Runs the solver in a case with the case's runtime environment, output to a log in the case.
solve_in() { (cd "$1" && . ./caseEnvironment && overPimpleDyMFoam > "${2:-log.solver}" 2>&1); }

# ---- 1. coupling overhead -------------------------------------------------------------------
if [ -z "${SKIP_OVERHEAD:-}" ]; then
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
fi

# ---- 2. cost per preset ------------------------------------------------------------------------
printf "\n| preset | cells | dt | serial wall-s/unit | np 2 wall-s/unit | np2/serial |\n|---|---|---|---|---|---|\n"
for preset in "${presets[@]}"; do
  dir="$work/preset-$preset"
  echo "{ \"preset\": \"$preset\", \"endTime\": 1000, \"writeInterval\": 1000 }" > "$work/$preset.json"
  "$driver" gen-case --config "$work/$preset.json" --out "$dir" --force >/dev/null
  (cd "$dir" && ./Allrun mesh >/dev/null)
  dt=$(foamDictionary -entry deltaT -value "$dir/system/caseParameters")
  cells=$(sed -n 's/^ *cells: *//p' "$dir/log.checkMesh")
  end=$(echo "$dt * $steps" | bc -l)
  sed -i "s/^endTime .*/endTime         $end;/" "$dir/system/caseParameters"
  solve_in "$dir" log.serial
  (cd "$dir" && rm -rf [1-9]* 0.[0-9]* postProcessing)
  cat > "$dir/system/decomposeParDict" <<EOD
FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }
numberOfSubdomains 2;
method hierarchical;
coeffs { n (2 1 1); }
EOD
  (cd "$dir" && . ./caseEnvironment && decomposePar -force > log.decomposePar 2>&1 &&
   mpirun --allow-run-as-root -np 2 overPimpleDyMFoam -parallel > log.parallel 2>&1) || true
  s_unit=$(per_unit "$dir/log.serial" "$dt"); p_unit=$(per_unit "$dir/log.parallel" "$dt")
  printf "| %s | %s | %s | %.2f | %.2f | %.2f |\n" "$preset" "$cells" "$dt" "$s_unit" "$p_unit" \
    "$(echo "$p_unit / $s_unit" | bc -l)"
done
echo "(seconds per unit from the solver's ExecutionTime between step 10 and the last of $steps steps"
echo " after the impulsive start, which costs more pressure iterations per step than developed flow;"
echo " for np 2 the master's ExecutionTime, which includes its MPI waits)"
