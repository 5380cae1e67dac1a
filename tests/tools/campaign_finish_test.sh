#!/usr/bin/env bash
# `tools/campaign.sh finish` on stand-in drivers: each rl run is stopped right after its next
# episode ends (not in the middle of one, as `stop` would) and nothing starts in its place, both
# under the queue (tools/rl_queue.py: two runs of one arm, each stopped on its own episodes) and
# under a shell (`A && B`, and `A & B; wait` on two cores); a campaign that is not an rl one is
# refused.
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
tmp=$(mktemp -d)
trap 'pkill -TERM -f "$tmp/" 2>/dev/null || true; rm -rf "$tmp"' EXIT
log=""
fail() { echo "FAIL: $*"; cat "$tmp/finish.out" "$log" 2>/dev/null; exit 1; }

# A checkout of its own: campaign.sh works from the folder above tools/.
mkdir -p "$tmp/tools" "$tmp/data/pretrained/paper-selected" "$tmp/data/pretrained/reduced-h10"
cp "$repo/tools/campaign.sh" "$repo/tools/rl_queue.py" "$repo/tools/rl_progress.py" \
  "$repo/tools/rl_campaign.py" "$tmp/tools/"
echo '{}' > "$tmp/data/pretrained/paper-selected/encoder-without-input-tensors.json"
echo '{}' > "$tmp/data/pretrained/reduced-h10/encoder.json"
bin="$tmp/runs/rl-paperSmall/bin"
mkdir -p "$bin/lib"
echo stand-in > "$bin/REVISION"

# A stand-in for `driver rl`: episodes of 6 s, each a "solver" child; after each, the line the real
# driver prints once its checkpoint is written. Stopped, it says how far into an episode it was.
cat > "$bin/driver" << 'STAND_IN'
#!/usr/bin/env bash
[ "$1" = --help ] && exit 0
seed=0
while [ $# -gt 0 ]; do
  case "$1" in --encoder) arm=$2 ;; --seed) seed=$2 ;; esac
  shift
done
trap 'true' TERM
episode=0
while true; do
  start=$(date +%s%N)
  sleep 6 &
  if ! wait $!; then
    echo "stand-in [$arm seed $seed]: stopped $((($(date +%s%N) - start) / 1000000)) ms into episode $((episode + 1))" >&2
    exit 1
  fi
  episode=$((episode + 1))
  echo "rl [$arm seed $seed]: episode $episode/100 mean Cd 1 std 0 t = $episode wall 0s" >&2
done
STAND_IN
chmod +x "$bin/driver"
mkdir -p "$tmp/runs/rl-medium-calibration"
cp -a "$bin" "$tmp/runs/rl-medium-calibration/"

episodes() { grep -c "^rl \[$1\]" "$log" || true; }

# CAMPAIGN RUN...: start CAMPAIGN, let each RUN ("ARM seed S") log an episode and get ~2.5 s into
# the next (stopping it now would lose that one), then finish: each must stop right after that
# episode, and nothing may start in its place.
finish_at_boundary() {
  local campaign=$1 runs="$tmp/runs/$1" run n line all status_line
  shift
  log="$runs/log"
  "$tmp/tools/campaign.sh" start "$campaign" > /dev/null
  for _ in $(seq 300); do
    all=1
    for run in "$@"; do [ "$(episodes "$run")" -ge 1 ] || all=0; done
    [ $all = 1 ] && break
    sleep 0.1
  done
  for run in "$@"; do [ "$(episodes "$run")" -ge 1 ] || fail "$campaign: $run logged no episode"; done
  sleep 2.5
  declare -A before
  for run in "$@"; do before[$run]=$(episodes "$run"); done
  CAMPAIGN_POLL_S=0.2 timeout 60 "$tmp/tools/campaign.sh" finish "$campaign" > "$tmp/finish.out" ||
    fail "$campaign: finish failed"
  pgrep -f "$runs/bin/driver" > /dev/null && fail "$campaign: a driver still runs after finish"
  for run in "$@"; do
    n=$(episodes "$run")
    [ "$n" -eq $((before[$run] + 1)) ] || fail "$campaign: $run: $n episodes logged, ${before[$run]} when finish began"
    grep -q "stopped right after \[$run\]: episode $n/100" "$tmp/finish.out" ||
      fail "$campaign: finish did not report $run's last episode ($n)"
    # Stopped early in the episode after its last logged one: at the boundary, not mid-episode.
    line=$(grep "^stand-in \[$run\]: stopped" "$log") || fail "$campaign: $run was not stopped by finish"
    [[ $line =~ stopped\ ([0-9]+)\ ms\ into\ episode\ ([0-9]+) ]] || fail "unexpected line: $line"
    [ "${BASH_REMATCH[2]}" -eq $((n + 1)) ] || fail "$campaign: $run: stopped in episode ${BASH_REMATCH[2]}, logged $n"
    [ "${BASH_REMATCH[1]}" -lt 2000 ] || fail "$campaign: $run: stopped ${BASH_REMATCH[1]} ms into an episode, not at its start"
  done
  sleep 1
  pgrep -f "$runs/bin/driver" > /dev/null && fail "$campaign: another run started after finish"
  grep -q " finish$" "$runs/history.log" || fail "$campaign: history.log has no finish line"
  status_line=$("$tmp/tools/campaign.sh" status "$campaign" | sed -n 1p)
  [[ $status_line == *": stopped,"* ]] || fail "$campaign: status says '$status_line' after finish (pack would refuse)"
  # Blind until analyse: the episodes' mean Cd that the drivers logged are not shown (the log's
  # last line made an episode's, as a driver writes it, for two drivers may end it otherwise).
  echo "rl [$1]: episode 99/100 mean Cd 0.5 std 0.1 t = 99 wall 0s" >> "$log"
  "$tmp/tools/campaign.sh" status "$campaign" | grep "log: rl \[" > "$tmp/status-log" ||
    fail "$campaign: status shows no driver line"
  grep -q "mean Cd" "$tmp/status-log" && fail "$campaign: status shows a mean Cd: $(cat "$tmp/status-log")"
  true
}

# The queue: the two runs it starts first (the references only: random seeds 0 and 1, two runs
# of one arm), and no third.
ARMS=references finish_at_boundary rl-paperSmall "random seed 0" "random seed 1"
[ "$(grep -c " from episode " "$log")" -eq 2 ] || fail "the queue started other runs than its first two"
# A shell of `stationary && random`: random never starts.
finish_at_boundary rl-medium-calibration "stationary seed 0"
grep -q "^rl \[random" "$log" && fail "rl-medium-calibration: random started after finish"
# Side by side on two cores (a shell waiting on both): each stops after its own next episode.
rm -f "$tmp/runs/rl-medium-calibration/"{log,history.log,pid}
WORKERS=2 finish_at_boundary rl-medium-calibration "stationary seed 0" "random seed 0"

# `stop` (at once, not at a boundary): the queue goes first, so no run starts in place of the
# drivers it stops.
log="$tmp/runs/rl-paperSmall/log"
ARMS=learners "$tmp/tools/campaign.sh" start rl-paperSmall > /dev/null
for _ in $(seq 100); do [ "$(pgrep -c -f "$bin/driver rl")" -ge 2 ] && break; sleep 0.1; done
[ "$(pgrep -c -f "$bin/driver rl")" -ge 2 ] || fail "the queue started no drivers"
"$tmp/tools/campaign.sh" stop rl-paperSmall > /dev/null
sleep 2
pgrep -f "$bin/driver rl" > /dev/null && fail "a driver runs after stop (or one started in place of those stopped)"
[[ $("$tmp/tools/campaign.sh" status rl-paperSmall | sed -n 1p) == *": stopped,"* ]] || fail "status after stop"

# Not running: nothing to do. Not an rl campaign: refused.
[[ $("$tmp/tools/campaign.sh" finish rl-paperSmall) == *"is not running"* ]] || fail "finish of a stopped campaign"
status=0
"$tmp/tools/campaign.sh" finish datasets-paper 2> "$tmp/err" || status=$?
[ "$status" -eq 2 ] && grep -q "finish is for the rl campaigns" "$tmp/err" || fail "finish of a non-rl campaign: status $status"
echo "campaign finish: OK"
