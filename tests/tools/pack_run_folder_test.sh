#!/usr/bin/env bash
# tools/pack_run_folder.sh on a fabricated rl output folder: what a resume needs is kept (run
# files, the two latest saved states of each case, 0, the mesh, commands, snapshots whole), the
# rest left out (earlier states, samples, solver logs, the snapshots' postProcess output), and
# packing twice gives the same bytes, also after a lock or postProcess output came and went.
set -euo pipefail
tool="$(cd "$(dirname "$0")/../.." && pwd)/tools/pack_run_folder.sh"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
out="$tmp/out"
fail() { echo "FAIL: $*"; exit 1; }
make_case() {  # CASE TIMES...
  mkdir -p "$1/system" "$1/constant/polyMesh" "$1/postProcessing/samples/0" "$1/commands"
  echo dict > "$1/system/controlDict"; echo mesh > "$1/constant/polyMesh/points"
  echo s > "$1/postProcessing/samples/0/samples.dat"; echo log > "$1/log.overPimpleDyMFoam"
  echo cmd > "$1/commands/agent"
  for t in "${@:2}"; do mkdir -p "$1/$t"; echo "U $t" > "$1/$t/U"; done
}
make_case "$out/developed/case" 0 50 150
echo '{}' > "$out/developed/developed.json"
make_case "$out/random-seed1/env0" 0 152 154.5 157
mkdir -p "$out/random-seed1/env0/160"          # a half-written state (no U): left out
echo '{}' > "$out/random-seed1/checkpoint.json"; echo '{}' > "$out/random-seed1/log.jsonl"
make_case "$out/random-seed1/snapshots/episode1" 152
echo '{}' > "$out/summary.json"
echo held > "$out/random-seed1/.perceptfoam.lock"
# The record of a taker killed before it linked the lock (driver/core/run_lock.hpp): litter.
echo held > "$out/random-seed1/.perceptfoam.lock.tmp.123.4567.0.node12"

"$tool" "$out" "$tmp/p1" > /dev/null || fail "pack failed"
"$tool" "$out" "$tmp/p2" > /dev/null || fail "pack failed"
for a in developed random-seed1 random-seed1.snapshots top; do
  [ -f "$tmp/p1/$a.tar.xz" ] || fail "no $a.tar.xz"
  cmp -s "$tmp/p1/$a.tar.xz" "$tmp/p2/$a.tar.xz" || fail "$a.tar.xz differs between two packs"
done
# What changes no packed file changes no pack: a start's lock taken and released in the
# developed flow's folder, and analyse's postProcess fields and logs in a snapshot (folder times
# moved on as they would be).
snap="$out/random-seed1/snapshots/episode1"
echo held > "$out/developed/.perceptfoam.lock"; rm "$out/developed/.perceptfoam.lock"
for f in 152/C 152/Cx 152/Cy 152/Cz 152/vorticity log.postProcess.vorticity; do
  echo d > "$snap/$f"
done
touch -d '2030-01-01' "$out/developed" "$snap" "$snap/152"
"$tool" "$out" "$tmp/p3" > /dev/null || fail "pack failed"
for a in developed random-seed1.snapshots; do
  cmp -s "$tmp/p1/$a.tar.xz" "$tmp/p3/$a.tar.xz" ||
    fail "$a.tar.xz changed with a lock or postProcess output"
done
# A packed file that changes does change its pack.
echo '{"episode": 1}' > "$out/random-seed1/log.jsonl"
"$tool" "$out" "$tmp/p4" > /dev/null || fail "pack failed"
cmp -s "$tmp/p1/random-seed1.tar.xz" "$tmp/p4/random-seed1.tar.xz" &&
  fail "a changed log.jsonl left its pack as it was"
mkdir "$tmp/back"
for p in "$tmp"/p1/*.tar.xz; do tar -xJf "$p" -C "$tmp/back"; done
b="$tmp/back/out"
for kept in developed/developed.json developed/case/150/U developed/case/50/U developed/case/0/U \
            developed/case/constant/polyMesh/points random-seed1/checkpoint.json \
            random-seed1/log.jsonl random-seed1/env0/157/U random-seed1/env0/154.5/U \
            random-seed1/env0/0/U random-seed1/env0/commands/agent \
            random-seed1/env0/system/controlDict random-seed1/snapshots/episode1/152/U \
            random-seed1/snapshots/episode1/postProcessing/samples/0/samples.dat summary.json; do
  [ -f "$b/$kept" ] || fail "$kept was not kept"
done
for dropped in random-seed1/env0/152 random-seed1/env0/160 random-seed1/env0/postProcessing \
               random-seed1/env0/log.overPimpleDyMFoam developed/case/postProcessing \
               random-seed1/.perceptfoam.lock random-seed1/.perceptfoam.lock.tmp.123.4567.0.node12 \
               random-seed1/snapshots/episode1/152/vorticity \
               random-seed1/snapshots/episode1/152/C \
               random-seed1/snapshots/episode1/log.postProcess.vorticity; do
  [ ! -e "$b/$dropped" ] || fail "$dropped was packed"
done
echo "pack_run_folder: ok"
