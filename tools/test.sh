#!/usr/bin/env bash
# Build PerceptFoam with warnings as errors and run the tests (unit tests and short runs of the
# real OpenFOAM solver). Usage: tools/test.sh [ctest arguments, e.g. -L solver]
# Without arguments (as CI runs it) every test but the long checks: label "long", the PPO
# known-answer check at the paper's budget, shedding against the long validation run and the
# overset methods' equivalence (~25 min of a core; run them with `tools/test.sh -L long`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PERCEPTFOAM_BUILD_DIR:-$root/build}"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DPERCEPTFOAM_WERROR=ON >/dev/null
cmake --build "$build" -j "$(nproc)"
if [ $# -eq 0 ]; then
  # The default suite must record every expected fault-table row (no long test records one).
  export PERCEPTFOAM_FAULT_TABLE_COMPLETE=1
  set -- -LE long
fi
ctest --test-dir "$build" --output-on-failure -j "$(nproc)" "$@"
