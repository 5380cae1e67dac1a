#!/usr/bin/env bash
# Copies the small, reusable part of a `driver validate` folder into the repository (data/):
# the table, JSON and manifest, the figures but the mesh pictures, and per case its config
# (perceptfoam.json), samples (samples.h5 + manifest), statistics and progress log. The
# OpenFOAM case itself (meshes, time folders) stays behind.
#   tools/pack_validation.sh runs/validation/medium data/validation/medium
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 VALIDATION_FOLDER DEST" >&2; exit 2; }
src=$1 dst=$2
[ -f "$src/validation.json" ] || { echo "$0: $src/validation.json not found (run driver validate first)" >&2; exit 1; }
mkdir -p "$dst"
cp "$src"/validation.md "$src"/validation.json "$src"/manifest.json "$dst/"
if [ -d "$src/figures" ]; then
  mkdir -p "$dst/figures"
  find "$src/figures" -maxdepth 1 -name '*.png' ! -name 'mesh_*' -exec cp {} "$dst/figures/" \;
fi
for case in "$src"/*/; do
  case=${case%/}
  [ -f "$case/perceptfoam.json" ] || continue
  name=$(basename "$case")
  mkdir -p "$dst/$name"
  for f in perceptfoam.json samples.h5 samples.h5.manifest.json validation-stats.json progress.jsonl; do
    [ -f "$case/$f" ] && cp "$case/$f" "$dst/$name/"
  done
done
echo "packed $src into $dst ($(du -sh "$dst" | cut -f1))"
