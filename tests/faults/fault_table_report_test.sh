#!/usr/bin/env bash
# faults.table_report: the fault-table report fails on each kind of bad table (a fault not
# survived, data lost, no runs, a skipped row, a row not in the list, a listed row missing from a
# whole-suite run) and passes a complete one. Fabricated tables, no tests run.
#   fault_table_report_test.sh REPORT_BINARY
set -uo pipefail
report=${1:?usage: fault_table_report_test.sh REPORT_BINARY}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
printf '# test list\nfaults\tA\nfaults\tB\nsolver\tC\n' > "$dir/expected.tsv"
row() { printf '{"fault": "%s", "runs": %s, "survived": %s, "data_lost": %s}\n' "$@"; }
failures=0
check() {  # check NAME WANT(0|1) COMPLETE LABELS: the table in $dir/table.jsonl
  local name=$1 want=$2 complete=$3 labels=$4 got
  PERCEPTFOAM_FAULT_TABLE="$dir/table.jsonl" PERCEPTFOAM_FAULT_TABLE_COMPLETE=$complete \
    "$report" --expected "$dir/expected.tsv" --labels "$labels" > "$dir/out.txt" 2>&1
  got=$?
  if [ "$got" -ne "$want" ]; then
    echo "FAILED: $name: exit $got, expected $want"; cat "$dir/out.txt"; failures=$((failures + 1))
  else
    echo "ok: $name (exit $got)"
  fi
}
{ row A 3 3 0; row B 1 1 0; } > "$dir/table.jsonl"
check "complete table of the built labels" 0 1 faults
check "solver row missing in a subset run" 0 0 faults,solver
check "solver row missing in a whole-suite run" 1 1 faults,solver
{ row A 3 2 0; row B 1 1 0; } > "$dir/table.jsonl"
check "a fault not survived" 1 0 faults
{ row A 3 3 1; row B 1 1 0; } > "$dir/table.jsonl"
check "data lost" 1 0 faults
{ row A 0 0 0; row B 1 1 0; } > "$dir/table.jsonl"
check "a row with no runs" 1 0 faults
{ row A 3 3 0; printf '{"fault": "B", "skipped": "no tmpfs"}\n'; } > "$dir/table.jsonl"
check "a skipped row" 1 0 faults
{ row A 3 3 0; row B 1 1 0; row D 1 1 0; } > "$dir/table.jsonl"
check "a row not in the list" 1 0 faults
[ "$failures" -eq 0 ] && echo "all checks passed"
exit $((failures > 0))
