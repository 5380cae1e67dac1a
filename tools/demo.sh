#!/usr/bin/env bash
# The main job on the small default case, from a fresh Debian 12 machine (run as root):
# install the packages, build, generate the two-cylinder case, run it with the agent's moves
# sent live through the coupling interface, and plot what the 200 pressure taps sampled.
# About 3-5 minutes on 2 cores (the simulation: 30 time units at ~4-7 wall-s per unit).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PERCEPTFOAM_BUILD_DIR:-$root/build}"
run="${1:-$root/runs/demo}"

"$root/tools/install-deps.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)" --target driver perceptFoam

"$build/driver/driver" gen-case --config "$root/cases/demo.json" --out "$run" --force
"$build/driver/driver" simulate --case "$run" --live
/usr/bin/python3 "$root/tools/plot_samples.py" "$run/samples.h5" "$run/samples.png" --case "$run"
echo "demo: samples in $run/samples.h5, figure $run/samples.png"
