#!/usr/bin/env bash
# Pack a partly simulated case so that a later session (a fresh checkout) can resume it instead
# of starting over: the case's dictionaries, mesh, command files, its latest written time and
# every sample so far; the other time folders and the logs are left out.
#   tools/pack_partial_case.sh CASE_DIR OUT.tar.xz
# Resume: mkdir -p PARENT && tar -xJf OUT.tar.xz -C PARENT, then rerun the command that made it
# (e.g. driver dataset ... --out PARENT): it continues from the packed time.
set -euo pipefail
case_dir=$(cd "${1:?usage: pack_partial_case.sh CASE_DIR OUT.tar.xz}" && pwd)
out=${2:?usage: pack_partial_case.sh CASE_DIR OUT.tar.xz}
latest=$(cd "$case_dir" && ls -d [0-9]* 2>/dev/null | grep -E '^[0-9.e+-]+$' | sort -g | tail -n 1)
[ -n "$latest" ] || { echo "pack_partial_case: $case_dir has no time folder" >&2; exit 1; }
name=$(basename "$case_dir")
keep=(system constant 0.orig commands postProcessing Allrun Allclean case.foam caseEnvironment
      perceptfoam.json)
[ "$latest" = 0 ] || keep+=("$latest")
[ -d "$case_dir/0" ] && keep+=(0)
[ -f "$case_dir/progress.jsonl" ] && keep+=(progress.jsonl)
tar -cJf "$out" -C "$(dirname "$case_dir")" "${keep[@]/#/$name/}"
echo "pack_partial_case: $case_dir at t = $latest -> $out ($(du -h "$out" | cut -f1))"
