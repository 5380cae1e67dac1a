#!/usr/bin/env bash
# Benchmark of the solver's cost (not a test): prints, from one run, the wall and CPU seconds per
# simulated unit of each mesh preset in developed flow for both overset donor searches
# (solver.oversetMethod), serial and `mpirun -np 2`, the ratios, and the cost exponent in cells.
#
#  1. Per preset: a data-set-like two-cylinder case (obstacle on its random chain, seed 1) is
#     developed from t = 0 (start-up kick on) to DEV with the default method, then each variant
#     runs on from that same state for UNITS more, the agent moving 0.4 -> -0.4 meanwhile:
#     trackingInverseDistance and inverseDistance, serial and np 2 (hierarchical 2 x 1). The rate
#     is taken from the solver's own ExecutionTime (CPU) and ClockTime (wall) between the first
#     and the last step of the run, so mesh reading and start-up are not counted.
#  2. The data rate: two small cases side by side (one per core) for PAIR_UNITS each, per method:
#     simulated units per wall hour of the pair.
#  3. LEVERS=1: candidate solver settings on the small preset from the same developed state, each
#     against the default over LEVER_UNITS: wall-s per unit and the change of the agent's and the
#     obstacle's mean Cd and Cl amplitude (kept only if they move by < 0.2%).
#
# Usage: benchmarks/solver_cost.sh [WORK_DIR] [PRESETS...]   (default: all four presets)
#   env DEV_small DEV_medium ... (developing units per preset; defaults 30, 10, 3, 3),
#       UNITS_small ... (timed units, >= ~30 wall s each; defaults 10, 2, 0.3, 0.3), PAIR_UNITS (default 10, 0 = skip),
#       LEVERS (default 0), LEVER_UNITS (default 10), SKIP_NP2=1, SKIP_COST=1 (parts 2-3 only)
# Nothing else should run on the machine meanwhile (serial runs use one core, np 2 both).
set -euo pipefail
shopt -s inherit_errexit   # a failure inside $(...) stops the script too
root=$(cd "$(dirname "$0")/.." && pwd)
driver="${PERCEPTFOAM_BUILD_DIR:-$root/build}/driver/driver"
work="${1:-$root/runs/bench-solver-cost}"; shift || true
presets=("$@"); [ ${#presets[@]} -gt 0 ] || presets=(small medium paperCoarse paperFine)
declare -A dev_default=([small]=30 [medium]=10 [paperCoarse]=3 [paperFine]=3)
declare -A units_default=([small]=10 [medium]=2 [paperCoarse]=0.3 [paperFine]=0.3)
pair_units="${PAIR_UNITS:-10}"
mkdir -p "$work" && work=$(cd "$work" && pwd)   # absolute: the helpers cd into cases
export WM_PROJECT_DIR=/usr/share/openfoam   # for foamDictionary (cases source their own)
py=/usr/bin/python3

param() { foamDictionary -entry "$2" -value "$1/system/caseParameters"; }
# per_unit LOG FIELD: seconds of FIELD (ExecutionTime = CPU, ClockTime = wall, whole seconds) per
# simulated unit between the first and the last step in LOG.
per_unit() {
  awk -v field="$2" '/^Time = /{t=$3}
    /^ExecutionTime = /{v=(field=="ExecutionTime") ? $3 : $7; n++; if (n==1){a=v; ta=t} b=v; tb=t}
    END{if (n > 1 && tb > ta) printf "%.3f", (b-a)/(tb-ta); else print "nan"}' "$1"
}
# set_method CASE METHOD NPROCS: the oversetSearch line for METHOD, voxel grids for NPROCS parts.
set_method() {
  local cells n zones line
  cells=$(sed -n 's/^ *cells: *//p' "$1/log.checkMesh")
  zones=$([ "$(param "$1" caseGeometry)" = twoCylinder ] && echo 3 || echo 2)
  n=$($py -c "import math; print(math.isqrt($cells // $3))")
  if [ "$2" = trackingInverseDistance ]; then
    line="method trackingInverseDistance; searchBoxDivisions ($(for _ in $(seq "$zones"); do printf "(%s %s 1) " "$n" "$n"; done));"
  else
    line="method inverseDistance;"
  fi
  sed -i "s/^oversetSearch .*/oversetSearch   { $line }/" "$1/system/caseParameters"
}
# fork SRC DST END: a copy of SRC's mesh, settings and latest state that runs on to END.
fork() {
  rm -rf "$2" && mkdir -p "$2"
  local latest; latest=$(cd "$1" && ls -d [0-9]* | sort -g | tail -n 1)
  (cd "$1" && cp -r 0 "$latest" constant system commands caseEnvironment perceptfoam.json "$2/")
  sed -i "s/^endTime .*/endTime         $3;/" "$2/system/caseParameters"
  sed -i "s/^writeInterval .*/writeInterval   $3;/" "$2/system/caseParameters"
  cp "$1/log.checkMesh" "$2/"
}
solve_serial() { (cd "$1" && . ./caseEnvironment && overPimpleDyMFoam > log.run 2>&1); }
solve_np2() {
  cat > "$1/system/decomposeParDict" <<EOD
FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }
numberOfSubdomains 2;
method hierarchical;
coeffs { n (2 1 1); }
EOD
  (cd "$1" && . ./caseEnvironment && decomposePar -latestTime > log.decomposePar 2>&1 &&
   mpirun --allow-run-as-root --oversubscribe -np 2 overPimpleDyMFoam -parallel > log.run 2>&1)
}
# developed PRESET: the developed case of PRESET (made once, reused by later calls).
developed() {
  local preset=$1 dir="$work/$1/developed" dev=${2} units=${3}
  if [ ! -f "$dir/done" ]; then
    rm -rf "$dir"
    local end first; end=$($py -c "print($dev + $units)")
    first=$($py -c "print(f'[{$dev / 3}, {2 * $dev / 3}, 0.4]')")
    cat > "$work/$preset.json" <<EOD
{ "preset": "$preset", "endTime": $dev, "writeInterval": $dev,
  "obstacle": { "mode": "random", "seed": 1 },
  "agent": { "commands": [$first, [$dev, $end, -0.4]] } }
EOD
    "$driver" gen-case --config "$work/$preset.json" --out "$dir" >/dev/null
    echo "solver_cost: developing $preset to t = $dev ($(date -u +%H:%M:%S))" >&2
    (cd "$dir" && ./Allrun > log.Allrun 2>&1)
    touch "$dir/done"
  fi
  echo "$dir"
}

# ---- 1. cost per preset -----------------------------------------------------------------------
results="$work/cost.tsv"
if [ -z "${SKIP_COST:-}" ]; then
printf "preset\tcells\tdt\tvariant\twall_per_unit\tcpu_per_unit\n" > "$results"
for preset in "${presets[@]}"; do
  dev_var="DEV_$preset"; units_var="UNITS_$preset"
  dev=${!dev_var:-${dev_default[$preset]}}; units=${!units_var:-${units_default[$preset]}}
  base=$(developed "$preset" "$dev" "$units")
  end=$($py -c "print($dev + $units)")
  cells=$(sed -n 's/^ *cells: *//p' "$base/log.checkMesh"); dt=$(param "$base" deltaT)
  for variant in tracking-serial classic-serial tracking-np2 classic-np2; do
    [ -n "${SKIP_NP2:-}" ] && [[ $variant == *np2 ]] && continue
    method=$([[ $variant == tracking* ]] && echo trackingInverseDistance || echo inverseDistance)
    nprocs=$([[ $variant == *np2 ]] && echo 2 || echo 1)
    dir="$work/$preset/$variant"
    fork "$base" "$dir" "$end"
    set_method "$dir" "$method" "$nprocs"
    echo "solver_cost: $preset $variant, t = $dev -> $end ($(date -u +%H:%M:%S))" >&2
    if [ "$nprocs" = 2 ]; then solve_np2 "$dir"; else solve_serial "$dir"; fi
    printf "%s\t%s\t%s\t%s\t%s\t%s\n" "$preset" "$cells" "$dt" "$variant" \
      "$(per_unit "$dir/log.run" ClockTime)" "$(per_unit "$dir/log.run" ExecutionTime)" >> "$results"
  done
done

$py - "$results" <<'EOD'
import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
cost = {(r["preset"], r["variant"]): (float(r["wall_per_unit"]), float(r["cpu_per_unit"])) for r in rows}
presets = list(dict.fromkeys(r["preset"] for r in rows))
cells = {r["preset"]: int(r["cells"]) for r in rows}
dts = {r["preset"]: r["dt"] for r in rows}
def cell(p, v, k=0):
    x = cost.get((p, v)); return "-" if x is None or math.isnan(x[k]) else f"{x[k]:.2f}"
def ratio(p, a, b):
    x, y = cost.get((p, a)), cost.get((p, b))
    return "-" if not x or not y else f"{x[0] / y[0]:.2f}"
print("| preset | cells | dt | tracking wall-s/unit (CPU) | inverseDistance wall-s/unit (CPU) "
      "| speed-up | np 2 tracking | np 2 inverseDistance | np 2 / serial (tracking) |")
print("|---|---|---|---|---|---|---|---|---|")
for p in presets:
    print(f"| {p} | {cells[p]:,} | {dts[p]} | {cell(p, 'tracking-serial')} ({cell(p, 'tracking-serial', 1)}) "
          f"| {cell(p, 'classic-serial')} ({cell(p, 'classic-serial', 1)}) "
          f"| {ratio(p, 'classic-serial', 'tracking-serial')} | {cell(p, 'tracking-np2')} "
          f"| {cell(p, 'classic-np2')} | {ratio(p, 'tracking-np2', 'tracking-serial')} |")
for variant in ("tracking-serial", "classic-serial"):
    pts = [(math.log(cells[p]), math.log(cost[(p, variant)][0])) for p in presets
           if (p, variant) in cost and not math.isnan(cost[(p, variant)][0])]
    if len(pts) >= 2:
        mx = sum(x for x, _ in pts) / len(pts); my = sum(y for _, y in pts) / len(pts)
        slope = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
        print(f"cost exponent ({variant}, wall-s per unit vs cells, least squares over "
              f"{len(pts)} presets): {slope:.2f}")
EOD
fi

# ---- 2. data rate: two small cases side by side ------------------------------------------------
if [ "$pair_units" != 0 ]; then
  base=$(developed small "${DEV_small:-${dev_default[small]}}" "${UNITS_small:-${units_default[small]}}")
  dev=$(param "$base" endTime); end=$($py -c "print($dev + $pair_units)")
  for method in trackingInverseDistance inverseDistance; do
    for k in 1 2; do fork "$base" "$work/pair/$method-$k" "$end"; set_method "$work/pair/$method-$k" "$method" 1; done
    t0=$(date +%s.%N)
    solve_serial "$work/pair/$method-1" & solve_serial "$work/pair/$method-2" & wait
    wall=$($py -c "print($(date +%s.%N) - $t0)")
    $py -c "print(f'two small cases side by side, $method: {2 * $pair_units / $wall * 3600:.0f} simulated units per wall hour ({$wall:.1f} s for 2 x $pair_units units, start-up included)')"
  done
fi

# ---- 3. levers on the small preset -------------------------------------------------------------
if [ "${LEVERS:-0}" = 1 ]; then
  base=$(developed small "${DEV_small:-${dev_default[small]}}" "${UNITS_small:-${units_default[small]}}")
  dev=$(param "$base" endTime); lever_units=${LEVER_UNITS:-10}
  end=$($py -c "print($dev + $lever_units)")
  # lever NAME SED-ON-fvSolution [ENVIRONMENT]: a variant of the default (tracking, serial) case,
  # run right after a run of the default itself, so that a drift of the machine's speed hits both
  # (the ratio is taken within the pair).
  solve_variant() {
    local dir="$work/levers/$1"; fork "$base" "$dir" "$end"
    [ -n "$2" ] && sed -i -E "$2" "$dir/system/fvSolution"
    [ -n "${3:-}" ] && echo "export $3" >> "$dir/caseEnvironment"
    solve_serial "$dir"
  }
  pair=0
  lever() {
    pair=$((pair + 1))
    solve_variant "default-$pair" ""
    if solve_variant "$1" "$2" "${3:-}"; then
      printf "%s\t%s\t%s\n" "$1" "$(per_unit "$work/levers/$1/log.run" ClockTime)" \
        "$(per_unit "$work/levers/default-$pair/log.run" ClockTime)"
    else
      printf "%s\tfailed: %s\t%s\n" "$1" \
        "$(grep -m1 -A3 'FOAM FATAL' "$work/levers/$1/log.run" | tail -n 2 | tr -s ' \n' ' ')" \
        "$(per_unit "$work/levers/default-$pair/log.run" ClockTime)"
    fi
  }
  {
    lever p-relTol-0.05 '/^    p$/,/^    \}/ s/relTol( +)0.01;/relTol\10.05;/'
    lever p-GAMG '/^    p$/,/^    \}/ { s/solver( +)PBiCGStab;/solver\1GAMG; smoother DILUGaussSeidel;/; s/ *preconditioner +DILU;//; }'
    lever pFinal-tol-1e-5 '/^    pFinal$/,/^    \}/ s/relTol( +)0;/relTol\10; tolerance 1e-05;/'
    lever no-momentumPredictor 's/momentumPredictor( +)true;/momentumPredictor\1false;/'
    # Allocation churn: glibc serves blocks over 128 kB (every field) by mmap and unmaps them on
    # free, so each step's temporaries fault their pages in again; keep them in the heap instead.
    lever malloc-heap "" "GLIBC_TUNABLES=glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=268435456"
    # Or another allocator that keeps freed pages (Debian's libjemalloc2, libtcmalloc-minimal4).
    for lib in /usr/lib/x86_64-linux-gnu/libjemalloc.so.2 /usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4; do
      if [ -f "$lib" ]; then lever "preload-$(basename "$lib" | cut -d. -f1)" "" "LD_PRELOAD=$lib"; fi
    done
  } > "$work/levers.tsv"
  $py - "$work/levers" "$work/levers.tsv" "$dev" <<'EOD'
import glob, os, sys
import numpy as np
root, table, t0 = sys.argv[1], sys.argv[2], float(sys.argv[3])
rows = [line.split("\t") for line in open(table).read().split("\n") if line]
def stats(name):
    path = glob.glob(os.path.join(root, name, "postProcessing", "agentTaps", "*", "samples.dat"))[0]
    a = np.loadtxt(path, comments="#")
    a = a[a[:, 0] > t0 + 1e-9]
    return a[:, 3].mean(), np.ptp(a[:, 4]) / 2, a[:, 5].mean(), np.ptp(a[:, 6]) / 2
def cpu_and_iterations(name):
    # CPU s per unit (ExecutionTime, 0.01 s resolution) and p solver iterations per step: the
    # iterations are deterministic, so they show a solver lever's effect through the noise.
    times, cpu, p_iterations, steps, t = [], [], 0, 0, 0.0
    for line in open(os.path.join(root, name, "log.run")):
        if line.startswith("Time = "):
            t = float(line.split()[2]); steps += 1
        elif line.startswith("ExecutionTime = "):
            times.append(t); cpu.append(float(line.split()[2]))
        elif "Solving for p," in line:
            p_iterations += int(line.rsplit("No Iterations", 1)[1])
    return (cpu[-1] - cpu[0]) / (times[-1] - times[0]), p_iterations / max(1, steps)
ref = stats("default-1")  # every default run gives the same samples (checked below)
print("| lever | wall-s/unit | its default run | ratio | CPU ratio | p iterations/step (default) | agent mean Cd | agent Cl amplitude | obstacle mean Cd | obstacle Cl amplitude |")
print("|---|---|---|---|---|---|---|---|---|---|")
for k, (name, rate, default) in enumerate(rows, start=1):
    assert stats(f"default-{k}") == ref, "the default runs differ"
    if rate.startswith("failed"):
        print(f"| {name} | {rate} | {float(default):.2f} | | | | | | | |")
        continue
    s = stats(name)
    rel = [f"{100 * (x - r) / r:+.3f}%" for x, r in zip(s, ref)]
    (cpu, its), (cpu0, its0) = cpu_and_iterations(name), cpu_and_iterations(f"default-{k}")
    print(f"| {name} | {float(rate):.2f} | {float(default):.2f} | {float(rate) / float(default):.3f} | "
          f"{cpu / cpu0:.3f} | {its:.1f} ({its0:.1f}) | "
          + " | ".join(f"{x:.4f} ({d})" for x, d in zip(s, rel)) + " |")
EOD
fi
echo "(rates from the solver's ClockTime (wall) and ExecutionTime (CPU) between the first and the"
echo " last step after the restart from the developed state; np 2: the master's clock)"
