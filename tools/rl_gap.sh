#!/usr/bin/env bash
# The diagnostics of docs/rl.md "The gap to stationary", on the real solver with rl-paperSmall's
# frozen binaries, from its runs (runs/rl-paperSmall/out: `tools/campaign.sh start rl-paperSmall`
# unpacks them from data/partial/ in a fresh checkout, and being finished they start nothing);
# ~230 simulated units, ~15 min on one core:
#   hold-baseline-seed3  the stationary arm from where baseline seed 3 stopped (t = 1,615.5,
#                        tools/rl_fork_state.py), 6 episodes of 10 units: the flow it left, held
#   jitter-0.03          the random arm with posMax 0.03 (tools/plans/rl-gap-jitter-0.03.json)
#   jitter-0.1           and 0.1, each 10 episodes from the campaign's developed flow (t = 150),
#                        the stationary run's first 10 episodes' flow times
# then tools/rl_gap.py's table into data/rl/campaign/gap/ (summary.json and each run's log).
#   tools/rl_gap.sh [WORK]   (WORK: where the runs go, runs/rl-gap by default; kept for a rerun)
set -euo pipefail
cd "$(dirname "$0")/.."
campaign=runs/rl-paperSmall
work=${1:-runs/rl-gap}
dest=data/rl/campaign/gap
if [ ! -x "$campaign/bin/driver" ] || [ ! -f "$campaign/out/baseline-seed3/checkpoint.json" ]; then
  echo "rl_gap: $campaign: no frozen driver or runs (tools/campaign.sh start rl-paperSmall" \
    "unpacks them)" >&2
  exit 1
fi
export PERCEPTFOAM_LIB_DIR=$campaign/bin/lib
rl() { "$campaign/bin/driver" rl --preset paperSmall --no-plot --resume --seed 0 \
  --weights data/pretrained/reduced-h10/encoder.json "$@"; }

[ -d "$work/hold-baseline-seed3/developed" ] ||
  /usr/bin/python3 tools/rl_fork_state.py "$campaign/out/baseline-seed3" "$work/hold-baseline-seed3"
rl --out "$work/hold-baseline-seed3" --episodes 6 --encoder stationary
for pos in 0.03 0.1; do
  if [ ! -d "$work/jitter-$pos/developed" ]; then
    mkdir -p "$work/jitter-$pos"
    cp -a "$campaign/out/developed" "$work/jitter-$pos/"
  fi
  rl --out "$work/jitter-$pos" --config "tools/plans/rl-gap-jitter-$pos.json" --episodes 10 \
    --encoder random
done

runs=()
for name in hold-baseline-seed3 jitter-0.03 jitter-0.1; do
  from="$work/$name/$( [ "$name" = hold-baseline-seed3 ] && echo stationary || echo random)-seed0"
  mkdir -p "$dest/$name"
  cp "$from"/log.jsonl "$from"/trajectory.jsonl "$from"/manifest.json "$dest/$name/"
  runs+=("$dest/$name")
done
/usr/bin/python3 tools/rl_gap.py "${runs[@]}" --stationary data/rl/campaign/runs/stationary-seed0 \
  --json "$dest/summary.json"
