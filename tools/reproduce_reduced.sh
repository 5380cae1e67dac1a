#!/usr/bin/env bash
# The paper's three results on the `reduced` preset, end to end, resumable stage by stage:
#   1. data sets (train 1,000 units + 4 x 100, small mesh)    driver dataset    (hours)
#   2. pretraining on the training set                        driver pretrain   (~5 min)
#   3. obstacle perception, pretrained vs baseline, 3 seeds    driver perceive   (~25 min)
#   4. PPO drag reduction: random reference, pretrained and baseline agents, 3 seeds each
#                                                              driver rl         (core-hours)
# Run it again after a kill or at the next session: finished stages are skipped, unfinished
# ones resume from their checkpoints. Everything goes under runs/reduced/ (RUNS to change).
#   tools/reproduce_reduced.sh [stage ...]      stages: data pretrain perceive rl (default: all)
# Stage `horizon` (not in the default list) is the experiment of docs/pretrain-perceive.md:
# pretraining with targets z_{t+H}, z_{t+2H} (HORIZON, default 10 = 1 unit) instead of the next
# two samples, then the perception comparison with that encoder (RUNS/pretrain-hH, perceive-hH).
# Environment: JOBS (default 2: one serial solver per core), SEEDS (default 3), DATASETS (the
# data-set folder, default RUNS/datasets).
set -euo pipefail
cd "$(dirname "$0")/.."
D=${DRIVER:-build/driver/driver}  # DRIVER: another build, or a stand-in to see the commands
RUNS=${RUNS:-runs/reduced}
DATASETS=${DATASETS:-$RUNS/datasets}
JOBS=${JOBS:-2}
SEEDS=${SEEDS:-3}
stages=("$@")
[ ${#stages[@]} -gt 0 ] || stages=(data pretrain perceive rl)
[ -x "$D" ] || { echo "reproduce: build first (tools/test.sh or cmake --build build)" >&2; exit 1; }
mkdir -p "$RUNS"
log() { echo "reproduce [$(date -u +%H:%M:%S)]: $*"; }

# pretrain OUT [driver options...]: pretrains into OUT unless it has finished (summary.json is
# written at the end); resumes from its checkpoint after a kill.
pretrain() {
  local out=$1
  shift
  [ -f "$out/summary.json" ] && return 0
  local resume=()
  [ -f "$out/checkpoint.json" ] && resume=(--resume)
  $D pretrain --data "$DATASETS/train.h5" --out "$out" "$@" "${resume[@]}"
}

# perceive ENCODER OUT: the SEEDS-seed perception comparison with the pretrained ENCODER; resumes
# from its checkpoint after a kill.
perceive() {
  [ -f "$2/summary.json" ] && return 0
  local resume=()
  [ -f "$2/checkpoint.json" ] && resume=(--resume)
  $D perceive --train "$DATASETS/train.h5" --test "$DATASETS"/test{1,2,3,4}.h5 \
    --pretrained "$1" --out "$2" --seeds "$SEEDS" "${resume[@]}"
}

for stage in "${stages[@]}"; do
  case "$stage" in
    data)
      # Finished sets committed under data/reduced/ are reused; the others are made (or resumed).
      mkdir -p "$DATASETS"
      missing=()
      for set in train test1 test2 test3 test4; do
        if [ -f "data/reduced/$set.h5" ] && [ ! -f "$DATASETS/$set.h5" ]; then
          cp "data/reduced/$set.h5" "data/reduced/$set.h5.manifest.json" "$DATASETS/"
        fi
        [ -f "$DATASETS/$set.h5" ] || missing+=("$set")
      done
      if [ ${#missing[@]} -gt 0 ]; then
        log "data sets to make: ${missing[*]}"
        $D dataset --preset reduced --out "$DATASETS" --set "${missing[@]}" --jobs "$JOBS"
      fi
      log "data sets done"
      ;;
    pretrain)
      pretrain "$RUNS/pretrain"
      log "pretraining done: $RUNS/pretrain/encoder.json"
      ;;
    perceive)
      perceive "$RUNS/pretrain/encoder.json" "$RUNS/perceive"
      log "perception done: $RUNS/perceive/summary.json"
      ;;
    rl)
      # --resume continues unfinished runs and skips finished ones.
      $D rl --preset reduced --encoder random --out "$RUNS/rl" --repeats "$SEEDS" --resume
      $D rl --preset reduced --encoder pretrained baseline --weights "$RUNS/pretrain/encoder.json" \
        --out "$RUNS/rl" --repeats "$SEEDS" --resume
      log "rl done: $RUNS/rl/summary.json, $RUNS/rl/rl.png"
      ;;
    horizon)
      H=${HORIZON:-10}
      echo "{\"horizon\": $H}" > "$RUNS/pretrain-h$H.json"
      pretrain "$RUNS/pretrain-h$H" --config "$RUNS/pretrain-h$H.json"
      perceive "$RUNS/pretrain-h$H/encoder.json" "$RUNS/perceive-h$H"
      log "horizon $H done: $RUNS/perceive-h$H/summary.json"
      ;;
    *) echo "reproduce: unknown stage '$stage' (data pretrain perceive rl horizon)" >&2; exit 2 ;;
  esac
done
