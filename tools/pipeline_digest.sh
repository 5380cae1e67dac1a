#!/usr/bin/env bash
# The whole pipeline in miniature (dataset tiny -> pretrain -> perceive -> rl tiny on the real
# solver, and rl on the synthetic environment), then a digest of every deterministic output.
# A refactor that claims "behaviour unchanged" runs this with the binaries from before and after
# and compares the two digests (tools/pipeline_digest.py OUT_A OUT_B).
#
#   tools/pipeline_digest.sh DRIVER_DIR OUT     DRIVER_DIR holds `driver` and lib/libperceptFoam.so
set -euo pipefail
bin=$(cd "${1:?usage: pipeline_digest.sh DRIVER_DIR OUT}" && pwd)
out=${2:?usage: pipeline_digest.sh DRIVER_DIR OUT}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)
export PERCEPTFOAM_LIB_DIR="$bin/lib"
driver="$bin/driver"

cat > "$out/pretrain.json" <<'JSON'
{"window": 10, "batchSize": 16, "chunks": 2, "steps": 60, "logEvery": 5, "checkpointEvery": 30,
 "learningRate": 1e-3, "validationFraction": 0.2, "validationWindows": 64}
JSON
cat > "$out/perceive.json" <<'JSON'
{"window": 10, "labelLag": 5, "batchSize": 16, "chunks": 2, "steps": 30, "evalEvery": 10,
 "trainEvalWindows": 64, "seeds": 1}
JSON

echo "pipeline: dataset tiny"
"$driver" dataset --preset tiny --out "$out/data" --jobs 2 > "$out/dataset.log" 2>&1
echo "pipeline: pretrain"
"$driver" pretrain --data "$out/data/train.h5" --out "$out/pretrain" \
  --config "$out/pretrain.json" --no-plot > "$out/pretrain.log" 2>&1
echo "pipeline: perceive"
tests=()
for t in test1 test2 test3 test4; do tests+=("$out/data/$t.h5"); done
"$driver" perceive --train "$out/data/train.h5" --test "${tests[@]}" \
  --pretrained "$out/pretrain/encoder.json" --out "$out/perceive" --config "$out/perceive.json" \
  --no-plot > "$out/perceive.log" 2>&1
echo "pipeline: rl tiny (real solver)"
"$driver" rl --preset tiny --weights "$out/pretrain/encoder.json" --encoder pretrained baseline \
  --out "$out/rl" --no-plot > "$out/rl.log" 2>&1
echo "pipeline: rl reduced (synthetic environment)"
"$driver" rl --preset reduced --environment synthetic --episodes 6 \
  --weights "$out/pretrain/encoder.json" --encoder pretrained baseline random stationary \
  --out "$out/rl-synthetic" --no-plot > "$out/rl-synthetic.log" 2>&1
/usr/bin/python3 "$here/pipeline_digest.py" "$out" > "$out/digest.txt"
echo "pipeline: digest in $out/digest.txt ($(wc -l < "$out/digest.txt") files)"
