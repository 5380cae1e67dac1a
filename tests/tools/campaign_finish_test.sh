#!/usr/bin/env bash
# `tools/campaign.sh finish` on stand-in drivers: each rl arm is stopped right after its next
# episode ends (not in the middle of one, as `stop` would), the campaign's shell starts no further
# arm, and a campaign that is not an rl one is refused.
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
tmp=$(mktemp -d)
trap 'pkill -TERM -f "$tmp/" 2>/dev/null || true; rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; cat "$tmp/finish.out" "$log" 2>/dev/null; exit 1; }

# A checkout of its own: campaign.sh works from the folder above tools/.
mkdir -p "$tmp/tools" "$tmp/data/pretrained/paper-selected"
cp "$repo/tools/campaign.sh" "$tmp/tools/"
echo '{}' > "$tmp/data/pretrained/paper-selected/encoder-without-input-tensors.json"
runs="$tmp/runs/rl-paperSmall" bin="$tmp/runs/rl-paperSmall/bin" log="$tmp/runs/rl-paperSmall/log"
mkdir -p "$bin/lib"
echo stand-in > "$bin/REVISION"

# A stand-in for `driver rl`: episodes of 4 s, each a "solver" child; after each, the line the real
# driver prints once its checkpoint is written. Stopped, it says how far into an episode it was.
cat > "$bin/driver" << 'EOF'
#!/usr/bin/env bash
[ "$1" = --help ] && exit 0
while [ $# -gt 0 ]; do [ "$1" = --encoder ] && arm=$2; shift; done
trap 'true' TERM
episode=0
while true; do
  start=$(date +%s%N)
  sleep 4 &
  if ! wait $!; then
    echo "stand-in [$arm]: stopped $((($(date +%s%N) - start) / 1000000)) ms into episode $((episode + 1))" >&2
    exit 1
  fi
  episode=$((episode + 1))
  echo "rl [$arm seed 0]: episode $episode/100 mean Cd 1 std 0 t = $episode wall 0s" >&2
done
EOF
chmod +x "$bin/driver"

episodes() { grep -c "^rl \[$1 seed" "$log" || true; }

# All arms: the two learners side by side, then (were the shell left alive) the references.
ARMS=all "$tmp/tools/campaign.sh" start rl-paperSmall > /dev/null
for _ in $(seq 100); do
  [ "$(episodes pretrained)" -ge 1 ] && [ "$(episodes baseline)" -ge 1 ] && break
  sleep 0.1
done
[ "$(episodes pretrained)" -ge 1 ] && [ "$(episodes baseline)" -ge 1 ] || fail "the stand-ins logged no episode"
sleep 2.5  # both are ~2.5 s into their next episode: stopping them now would lose it
declare -A before=([pretrained]="$(episodes pretrained)" [baseline]="$(episodes baseline)")
CAMPAIGN_POLL_S=0.2 timeout 60 "$tmp/tools/campaign.sh" finish rl-paperSmall > "$tmp/finish.out" ||
  fail "finish failed"

pgrep -f "$bin/driver" > /dev/null && fail "a driver still runs after finish"
for arm in pretrained baseline; do
  n=$(episodes "$arm")
  [ "$n" -eq $((before[$arm] + 1)) ] || fail "$arm: $n episodes logged, ${before[$arm]} when finish began"
  grep -q "$arm stopped right after \[$arm seed 0\]: episode $n/100" "$tmp/finish.out" ||
    fail "finish did not report $arm's last episode ($n)"
  # Stopped early in the episode after its last logged one: at the boundary, not mid-episode.
  line=$(grep "^stand-in \[$arm\]: stopped" "$log") || fail "$arm was not stopped by finish"
  [[ $line =~ stopped\ ([0-9]+)\ ms\ into\ episode\ ([0-9]+) ]] || fail "unexpected line: $line"
  [ "${BASH_REMATCH[2]}" -eq $((n + 1)) ] || fail "$arm: stopped in episode ${BASH_REMATCH[2]}, logged $n"
  [ "${BASH_REMATCH[1]}" -lt 2000 ] || fail "$arm: stopped ${BASH_REMATCH[1]} ms into an episode, not at its start"
done
sleep 1
grep -q "^rl \[random seed\|^rl \[stationary seed" "$log" && fail "the references started after finish"
pgrep -f "$bin/driver" > /dev/null && fail "the shell started another arm after finish"
grep -q " finish$" "$runs/history.log" || fail "history.log has no finish line"
status_line=$("$tmp/tools/campaign.sh" status rl-paperSmall | sed -n 1p)
[[ $status_line == *": stopped,"* ]] || fail "status says '$status_line' after finish (pack would refuse)"

# Not running: nothing to do. Not an rl campaign: refused.
[[ $("$tmp/tools/campaign.sh" finish rl-paperSmall) == *"is not running"* ]] || fail "finish of a stopped campaign"
status=0
"$tmp/tools/campaign.sh" finish datasets-paper 2> "$tmp/err" || status=$?
[ "$status" -eq 2 ] && grep -q "finish is for the rl campaigns" "$tmp/err" || fail "finish of a non-rl campaign: status $status"
echo "campaign finish: OK"
