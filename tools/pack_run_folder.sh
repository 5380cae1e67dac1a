#!/usr/bin/env bash
# Pack a stopped `driver rl` output folder so that a fresh checkout resumes it (--resume), one
# archive per part, so that parts that did not change pack to the same bytes (git stores them
# once): PACK_DIR/developed.tar.xz, PACK_DIR/<run>.tar.xz (checkpoints, logs, manifests, and of
# each OpenFOAM case only what a restart from its saved state needs: dictionaries, mesh, command
# file, the two latest time folders and 0), PACK_DIR/<run>.snapshots.tar.xz (the snapshot cases,
# whole but for what tools/plot_flow.py derives from them) and PACK_DIR/top.tar.xz (OUT's own
# files). Left out of the cases: earlier time folders, the samples in postProcessing/ (the run's
# logs hold what it took from them; a restarted solver writes new ones) and solver logs; of the
# snapshots, the fields and logs `postProcess` writes for the figures (C, Cx-Cz, vorticity,
# log.postProcess.*: made again when plotted).
#   tools/pack_run_folder.sh OUT_DIR PACK_DIR
# Resume: for p in PACK_DIR/*.tar.xz; do tar -xJf "$p" -C PARENT_OF_OUT_DIR; done, then the same
# driver rl command with --resume.
set -euo pipefail
dir=$(cd "${1:?usage: pack_run_folder.sh OUT_DIR PACK_DIR}" && pwd)
pack_dir=${2:?usage: pack_run_folder.sh OUT_DIR PACK_DIR}
mkdir -p "$pack_dir"
pack_dir=$(cd "$pack_dir" && pwd)
parent=$(dirname "$dir")
name=$(basename "$dir")
excludes=$(mktemp)
trap 'rm -f "$excludes"' EXIT
# Every case outside snapshots/: a folder with system/controlDict.
find "$dir" -path '*/snapshots' -prune -o -path '*/system/controlDict' -print |
  while read -r dict; do
    case_dir=$(dirname "$(dirname "$dict")")
    rel=${case_dir#"$parent"/}
    # The two latest saved states: a run stopped after the solver wrote a state but before the
    # checkpoint that names it resumes from the one before (restoreState drops later ones).
    keep=$(cd "$case_dir" && for t in $(ls -d [0-9]* 2>/dev/null | grep -E '^[0-9.e+-]+$'); do
      if [ -f "$t/U" ]; then echo "$t"; fi; done | sort -g | tail -n 2)
    for t in $(cd "$case_dir" && ls -d [0-9]* 2>/dev/null | grep -E '^[0-9.e+-]+$'); do
      [ "$t" = 0 ] || echo "$keep" | grep -qxF "$t" || echo "$rel/$t"
    done
    echo "$rel/postProcessing"
    (cd "$case_dir" && ls -d log.* 2>/dev/null || true) | sed "s|^|$rel/|"
  done > "$excludes"
# The fields and logs postProcess adds to a snapshot (tools/plot_flow.py, at `campaign.sh
# analyse`): as tar patterns, and as find tests for the folder times below.
derived=('*/snapshots/*/log.postProcess.*' '*/snapshots/*/[0-9]*/C' '*/snapshots/*/[0-9]*/C[xyz]'
  '*/snapshots/*/[0-9]*/vorticity')
derived_tests=()
for pattern in "${derived[@]}"; do derived_tests+=(! -path "$pattern"); done
# A folder's time is set to that of its newest entry that is packed, so that what does not change
# the packed files does not change the pack either: a run's lock taken and released (the
# developed flow's folder at every start) or a snapshot plotted.
find "$dir" -depth -type d | while read -r folder; do
  newest=$(find "$folder" -mindepth 1 -maxdepth 1 ! -name '*.lock' ! -name '.perceptfoam.lock.*' \
    "${derived_tests[@]}" \
    -printf '%T@\n' | sort -n | tail -n 1)
  [ -z "$newest" ] || touch -m -d "@$newest" "$folder"
done
# Same files, same bytes: sorted names, the files' own times, no owner names.
archive() {
  tar -cJf "$1" -C "$parent" --sort=name --numeric-owner --exclude-from="$excludes" \
    --exclude='*.lock' --exclude='.perceptfoam.lock.*' "${derived[@]/#/--exclude=}" "${@:2}"
}
top=()
for entry in "$dir"/*; do
  part=$(basename "$entry")
  if [ ! -d "$entry" ]; then top+=("$name/$part"); continue; fi
  if [ -d "$entry/snapshots" ]; then
    archive "$pack_dir/$part.snapshots.tar.xz" "$name/$part/snapshots"
    archive "$pack_dir/$part.tar.xz" --exclude="$name/$part/snapshots" "$name/$part"
  else
    archive "$pack_dir/$part.tar.xz" "$name/$part"
  fi
done
[ ${#top[@]} -eq 0 ] || archive "$pack_dir/top.tar.xz" "${top[@]}"
echo "pack_run_folder: $dir -> $pack_dir ($(du -sh "$pack_dir" | cut -f1) in $(ls "$pack_dir" | wc -l) archives; $(wc -l < "$excludes") paths left out)"
