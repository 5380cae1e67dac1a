#!/usr/bin/env bash
# The whole pipeline in miniature, from a fresh Debian 12 machine (run as root): install, build,
# tiny data sets on the real solver, pretraining, perception (pretrained vs baseline), a few RL
# episodes on the real solver (pretrained, baseline and the stationary reference), RL on the
# synthetic wake (a learning curve in seconds), and the figure gallery. On 2 free cores from a
# clean clone: build 5.0 min, steps 3-8 5.2 min (10.2 min in all with the packages present); a
# fresh machine adds the install (~0.9 GB of Debian packages, ~5 min). Each step prints its
# number and the time so far; a rerun goes on from the finished data sets.
#   tools/pipeline.sh [RUN_DIR]        (default runs/pipeline; SKIP_BUILD=1 skips install + build,
#                                       SYNTHETIC_EPISODES=N shortens step 7)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PERCEPTFOAM_BUILD_DIR:-$root/build}"
run="${1:-$root/runs/pipeline}"
driver="$build/driver/driver"
export PERCEPTFOAM_LIB_DIR="$build/lib"
start=$SECONDS
step() { printf 'pipeline [%s/8] %4ds: %s\n' "$1" $((SECONDS - start)) "$2"; }

if [ "${SKIP_BUILD:-0}" != 1 ]; then
  step 1 "installing Debian's packages (tools/install-deps.sh)"
  "$root/tools/install-deps.sh"
  step 2 "building the driver and the OpenFOAM plugin"
  cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$build" -j "$(nproc)" --target driver perceptFoam >/dev/null
fi
mkdir -p "$run"
log() { echo "          (log: $run/$1.log)"; }

step 3 "data sets on the small mesh: train 10 units, test1-4 5 units each, 2 solvers side by side"
log dataset
"$driver" dataset --preset tiny --out "$run/datasets" --jobs 2 > "$run/dataset.log" 2>&1
D="$run/datasets"

step 4 "pretraining on train.h5 (windows of 10 frames, 300 steps)"
log pretrain
rm -rf "$run/pretrain"
echo '{"window": 10, "batchSize": 16, "chunks": 2, "steps": 300, "logEvery": 25,
  "checkpointEvery": 100, "validationFraction": 0.2, "validationWindows": 64}' > "$run/pretrain.json"
"$driver" pretrain --data "$D/train.h5" --out "$run/pretrain" --config "$run/pretrain.json" \
  > "$run/pretrain.log" 2>&1

step 5 "perception: pretrained vs baseline, 2 seeds, on the 4 test sets"
log perceive
rm -rf "$run/perceive"
echo '{"window": 10, "labelLag": 5, "batchSize": 16, "chunks": 2, "steps": 200, "evalEvery": 10,
  "trainEvalWindows": 64, "seeds": 2}' > "$run/perceive.json"
"$driver" perceive --train "$D/train.h5" --test "$D"/test{1,2,3,4}.h5 \
  --pretrained "$run/pretrain/encoder.json" --out "$run/perceive" --config "$run/perceive.json" \
  > "$run/perceive.log" 2>&1

step 6 "RL on the real solver: 2 episodes x 2 actions each for pretrained, baseline, stationary"
log rl
rm -rf "$run/rl"
"$driver" rl --preset tiny --weights "$run/pretrain/encoder.json" \
  --encoder pretrained baseline stationary --out "$run/rl" > "$run/rl.log" 2>&1

episodes=${SYNTHETIC_EPISODES:-30}
step 7 "RL on the synthetic wake: $episodes episodes, pretrained vs baseline vs random"
log rl-synthetic
rm -rf "$run/rl-synthetic"
"$driver" rl --preset reduced --environment synthetic --episodes "$episodes" \
  --weights "$run/pretrain/encoder.json" --encoder pretrained baseline random --out "$run/rl-synthetic" > "$run/rl-synthetic.log" 2>&1

step 8 "the figure gallery"
log figures
/usr/bin/python3 "$root/tools/make_figures.py" --out "$run/figures" --datasets "$D" \
  --pretrain "$run/pretrain" --perceive "$run/perceive" --rl "$run/rl" \
  --sensitivity-data "$D/test1.h5" > "$run/figures.log" 2>&1

printf 'pipeline: done in %ds. Where to look:\n' $((SECONDS - start))
echo "  $run/figures/README.md         the gallery: flow, pretraining loss, perception, RL, sensitivity"
echo "  $run/perceive/summary.json     test MSE of pretrained and baseline, their ratio"
echo "  $run/rl/summary.json           mean Cd per encoder on the real solver"
echo "  $run/rl-synthetic/rl.png       learning curves on the synthetic wake"
echo "  the same stages at full size: README.md (The pipeline), docs/results.md (what they measured)"
