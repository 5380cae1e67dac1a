#!/usr/bin/env bash
# Build PerceptFoam with warnings as errors and run every test (unit tests and short runs of the
# real OpenFOAM solver). Usage: tools/test.sh [ctest arguments, e.g. -L solver]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PERCEPTFOAM_BUILD_DIR:-$root/build}"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DPERCEPTFOAM_WERROR=ON >/dev/null
cmake --build "$build" -j "$(nproc)"
# The whole suite (no arguments, as CI runs it) must record every expected fault-table row.
[ $# -eq 0 ] && export PERCEPTFOAM_FAULT_TABLE_COMPLETE=1
ctest --test-dir "$build" --output-on-failure -j "$(nproc)" "$@"
