#!/usr/bin/env bash
# tools/pipeline.sh, the README's first command, end to end on the real solver (the build is the
# test suite's own; 6 synthetic episodes instead of 30): every step runs, every stage writes its
# results, and the gallery holds the figures of every stage.
#   pipeline_test.sh BUILD_DIR [DATASETS]
# DATASETS: finished `driver dataset --preset tiny` output (the suite's fixture). Its copy is where
# step 3 resumes from, as a rerun of pipeline.sh does: the sets are not simulated twice.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
run=$(mktemp -d)
trap 'rm -rf "$run"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
if [ -n "${2:-}" ]; then
  [ -s "$2/train.h5" ] || fail "$2 holds no finished data sets (ctest's solver.tiny_datasets makes them)"
  cp -a "$2" "$run/datasets"
fi
PERCEPTFOAM_BUILD_DIR="${1:?usage: pipeline_test.sh BUILD_DIR}" SKIP_BUILD=1 SYNTHETIC_EPISODES=6 \
  "$root/tools/pipeline.sh" "$run" > "$run.out" 2>&1 || { cat "$run.out"; fail "pipeline.sh failed"; }
grep -q "pipeline: done" "$run.out" || fail "no closing line"
for f in datasets/train.h5 datasets/test4.h5 pretrain/encoder.json perceive/summary.json \
         rl/summary.json rl-synthetic/summary.json figures/README.md; do
  [ -s "$run/$f" ] || fail "$f missing"
done
for png in flow_fixed pretrain_loss perceive_errors perceive_trajectories rl_curves; do
  [ -s "$run/figures/$png.png" ] || fail "figures/$png.png missing"
  grep -q "($png.png)" "$run/figures/README.md" || fail "the gallery does not show $png.png"
done
/usr/bin/python3 - "$run" <<'PY' || fail "summaries"
import json, sys
run = sys.argv[1]
p = json.load(open(f"{run}/perceive/summary.json"))
assert set(p["agents"]) == {"pretrained", "baseline"}, p["agents"].keys()
r = json.load(open(f"{run}/rl/summary.json"))
assert {"pretrained", "baseline", "stationary"} <= set(r["encoders"]), r["encoders"].keys()
PY
rm -f "$run.out"
echo "pipeline: ok"
