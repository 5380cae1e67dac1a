#!/usr/bin/env bash
# Build PerceptFoam with warnings as errors and run the tests (unit tests and short runs of the
# real OpenFOAM solver). Usage: tools/test.sh [ctest arguments, e.g. -L solver]
# Without arguments (as CI runs it) every test but the long checks: label "long", the PPO
# known-answer check at the paper's budget, shedding against the long validation run and the
# overset methods' equivalence (~25 min of a core; run them with `tools/test.sh -L long`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${PERCEPTFOAM_BUILD_DIR:-$root/build}"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DPERCEPTFOAM_WERROR=ON >/dev/null
cmake --build "$build" -j "$(nproc)"
if [ $# -eq 0 ]; then
  # The default suite must record every expected fault-table row (no long test records one).
  export PERCEPTFOAM_FAULT_TABLE_COMPLETE=1
  set -- -LE long
fi
# The SLURM daemons running now ("pid name"): the suite must leave none of its own behind (the
# fixture test slurm.stop ends what slurm.start started; a cluster running before stays).
daemons() { for d in munged slurmctld slurmd; do pgrep -l -x "$d" || true; done | sort; }
before=$(daemons)
status=0
ctest --test-dir "$build" --output-on-failure -j "$(nproc)" "$@" || status=$?
left=$(comm -13 <(echo "$before") <(daemons))
if [ -n "$left" ]; then
  echo "tools/test.sh: the suite left daemons running that it started (pid name):" >&2
  echo "$left" >&2
  echo "  slurm.stop (tests/slurm/CMakeLists.txt: tools/slurm-local.sh stop --record) should have" \
       "stopped them; stop them with: kill $(echo "$left" | cut -d' ' -f1 | tr '\n' ' ')" >&2
  status=1
fi
exit $status
