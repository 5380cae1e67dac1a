#!/usr/bin/env bash
# Long runs that span sessions, one command each: start (or resume) in the background from a
# frozen copy of the binaries, show where they stand, stop them at a restart point, pack their
# state into data/partial/ so that a fresh checkout resumes them. The ledger of what runs is
# data/LEDGER.md.
#
#   tools/campaign.sh start  NAME   resume NAME in the background (unpacks data/partial/NAME/ first
#                                   when runs/NAME is absent; freezes the binaries once)
#   tools/campaign.sh status [NAME] each case's simulated time and the log's last line; an rl
#                                   campaign's arms: runs done, episodes and hours left
#                                   (tools/rl_progress.py)
#   tools/campaign.sh stop   NAME   stop the solvers and the driver (SIGTERM); the next start
#                                   goes on from each case's last written time
#   tools/campaign.sh finish NAME   an rl campaign: stop each driver right after its next episode
#                                   ends (its checkpoint), so no episode is lost; waits for them
#                                   (at most one episode, ~10 min on paperSmall); then pack
#   tools/campaign.sh drain  NAME   a study: start no new job, let the running ones finish, then
#                                   end (`stop` loses each job's steps since its checkpoint, and
#                                   all of a perceive job from binaries before perceive had them)
#   tools/campaign.sh pack   NAME   pack every unfinished case of a stopped NAME into
#                                   data/partial/NAME/<case>.tar.xz
#   tools/campaign.sh analyse NAME  an rl campaign's result into data/rl/..., refused until every
#                                   run it makes is finished (a partial run's endpoint is not read)
# Campaigns (NAME):
#   datasets-paper   driver dataset --preset paper (train 5,000 units, tests 4 x 500), 2 jobs;
#                    a finished set is copied to data/paper/ by hand (`pack` says which) and
#                    then left out
#   perception-paper tools/perception_study.py on data/paper/ (issue 23): pretraining 5 seeds x
#                    h in {1, 10}, then fine-tuning 3 protocols x 3 label budgets x 5 seeds, 2 jobs;
#                    `pack` keeps the study folder without the fine-tuned weights
#   tasks-paper      issue 26's perception targets (tools/plans/tasks-paper.json) on data/paper/
#                    with perception-paper's encoders, JOBS jobs (1 or 2, default 2); packed as a
#                    study. It freezes its own binaries: after 65b3546 the probe computes its
#                    hidden states once (several times quicker); the full protocol is the same
#                    algorithm, though not the same bits (65b3546 was built for AVX-512, HEAD for
#                    x86-64-v3)
#   rl-paperSmall    driver rl --preset paperSmall: pretrained (WEIGHTS, default the encoder the
#                    perception study selects, data/pretrained/paper-selected) and baseline,
#                    5 seeds each, and the random (3 seeds) and stationary references over the
#                    same developed flow: 14 runs on WORKERS cores (default 2), each core taking
#                    the next run as it frees (tools/rl_queue.py: begun runs first, then the
#                    learners' by seed, then the references'). ARMS=learners or ARMS=references
#                    queues only those;
#                    `pack` keeps runs/rl-paperSmall/out (tools/pack_run_folder.sh)
#   rl-lift-paperSmall  issue 26's RL task: lift-fluctuation reduction (tools/plans/rl-lift-
#                    fluctuation.json: 50 episodes x 10 actions), pretrained (the selected encoder)
#                    and baseline, 3 seeds each, queued on WORKERS cores, from rl-paperSmall's developed
#                    flow and frozen binaries; its references are rl-paperSmall's, re-scored
#                    (tools/rl_campaign.py --metric lift_std --references data/rl/campaign/runs:
#                    their committed logs, so a fresh checkout needs none of rl-paperSmall's packs)
#   rl-medium-calibration  the stationary and random references on the medium mesh, ~200 units
#                    each (tools/plans/rl-medium-*.json), one after the other on one core, side by
#                    side with WORKERS=2; its 150-unit developed flow cannot be stopped midway
#                    (driver rl makes it whole or starts it again), so start it with an hour or
#                    more of the session left
#   headroom         the reference policies on two flows, each over the same flow times
#                    (tools/headroom.py, tools/plans/headroom.json; docs/rl.md "Headroom"):
#                    31 runs of ~160 units on WORKERS cores (default 2); the fixed flow starts
#                    from rl-paperSmall's developed flow (from its pack in a fresh checkout);
#                    `stop` loses at most one episode (two decisions) of each running setting;
#                    `pack` keeps runs/headroom/out/<flow> (tools/pack_run_folder.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
action=${1:?usage: campaign.sh start|status|finish|drain|stop|pack|analyse NAME}
name=${2:-datasets-paper}
runs="$root/runs/$name"
bin="$runs/bin"                 # the frozen driver and plugin this campaign runs with
build="${PERCEPTFOAM_BUILD_DIR:-$root/build}"  # where a first start freezes them from (as tools/test.sh)
partial="$root/data/partial/$name"

# The encoder the perception study selects on validation (perception_study.py select,
# docs/perception-study.md), in the form the RL campaigns' frozen d4eb9d9 reads (it predates the
# input_mean / input_std tensors and refuses them); WEIGHTS=FILE overrides it.
selected_weights() {
  local weights=${WEIGHTS:-$root/data/pretrained/paper-selected/encoder-without-input-tensors.json}
  [ -f "$weights" ] || { echo "campaign: $weights is missing: run tools/perception_study.py select runs/perception-paper/study --copy-to data/pretrained/paper-selected (or give WEIGHTS=FILE)" >&2; exit 1; }
  echo "$weights"
}

# Another campaign's frozen binaries, for a campaign that must run with the same ones (from its
# runs/ folder, or from its pack in a fresh checkout).
borrow_binaries() {
  if [ -x "$bin/driver" ]; then return; fi
  mkdir -p "$runs"
  if [ -x "$root/runs/$1/bin/driver" ]; then cp -a "$root/runs/$1/bin" "$runs/"
  else tar -xJf "$root/data/partial/$1/bin.tar.xz" -C "$runs"; fi
  echo "campaign: took $1's frozen binaries ($(cat "$bin/REVISION"))"
}

# The runs of an rl campaign, as ENCODER:RUNS (seeds 0 .. RUNS-1); ARMS picks rl-paperSmall's.
rl_plan() {
  case "$1" in
    rl-paperSmall)
      case "${ARMS:-all}" in
        all) echo "pretrained:5 baseline:5 random:3 stationary:1" ;;
        learners) echo "pretrained:5 baseline:5" ;;
        references) echo "random:3 stationary:1" ;;
        *) echo "campaign: ARMS=${ARMS} (allowed: all, learners, references)" >&2; exit 2 ;;
      esac ;;
    rl-lift-paperSmall) echo "pretrained:3 baseline:3" ;;
    rl-medium-calibration) echo "stationary:1 random:1" ;;
  esac
}

command_of() {
  local weights rl
  case "$1" in
    datasets-paper)
      # Sets already committed under data/paper/ are finished: only the others run.
      local sets=""
      for set in train test1 test2 test3 test4; do
        [ -f "$root/data/paper/$set.h5" ] || sets="$sets $set"
      done
      [ -n "$sets" ] || { echo "campaign: every set is in data/paper/" >&2; exit 0; }
      echo "$bin/driver dataset --preset paper --out $runs/datasets --jobs 2 --set$sets" ;;
    perception-paper)
      for set in train test1 test2 test3 test4; do
        [ -f "$root/data/paper/$set.h5" ] ||
          { echo "campaign: data/paper/$set.h5 is not finished (campaign datasets-paper)" >&2; exit 1; }
      done
      local tool="/usr/bin/python3 $root/tools/perception_study.py"
      echo "$tool plan $runs/study && $tool run $runs/study --driver $bin/driver --jobs 2" ;;
    tasks-paper)
      for h in 1 10; do for seed in 1 2 3 4 5; do
        [ -f "$root/runs/perception-paper/study/pretrain/h${h}_seed$seed/encoder.json" ] ||
          { echo "campaign: perception-paper's pretraining h$h seed $seed is not finished" >&2; exit 1; }
      done; done
      local tool="/usr/bin/python3 $root/tools/perception_study.py"
      # JOBS=1 leaves the other core to a campaign beside it; `stop` and `start` change it.
      case "${JOBS:-2}" in 1 | 2) ;; *) echo "campaign: JOBS=${JOBS} (allowed for $1: 1, 2)" >&2; exit 2 ;; esac
      echo "$tool plan $runs/study --plan $root/tools/plans/tasks-paper.json && $tool run $runs/study --driver $bin/driver --jobs ${JOBS:-2}" ;;
    rl-paperSmall)
      # Every run of the arms ARMS names, on WORKERS cores, each core taking the next run as it
      # frees (tools/rl_queue.py, which says in what order). The learners take the selected
      # encoder; the references started with the reduced horizon-10 file (only its input
      # standardisation reaches them) and keep it.
      local reduced="$root/data/pretrained/reduced-h10/encoder.json" plan selected
      local weights_of="random=$reduced stationary=$reduced"
      plan=$(rl_plan "$1") || exit 2
      if [ "${ARMS:-all}" != references ]; then
        selected=$(selected_weights) || exit 1
        weights_of="pretrained=$selected baseline=$selected $weights_of"
      fi
      echo "/usr/bin/python3 $root/tools/rl_queue.py --driver $bin/driver --out $runs/out --workers ${WORKERS:-2} --episodes 100 --plan $plan --weights $weights_of -- --preset paperSmall --no-plot" ;;
    rl-lift-paperSmall)
      weights=$(selected_weights) || exit 1
      echo "/usr/bin/python3 $root/tools/rl_queue.py --driver $bin/driver --out $runs/out --workers ${WORKERS:-2} --episodes 50 --plan $(rl_plan "$1") --weights pretrained=$weights baseline=$weights -- --preset paperSmall --config $root/tools/plans/rl-lift-fluctuation.json --no-plot" ;;
    rl-medium-calibration)
      # Issue 22 item 7: the small mesh's level against the medium one, the references only,
      # ~200 units each after a 150-unit developed flow (~550 units at ~25 s/unit: ~4 core-hours).
      # On WORKERS=2 cores the two run side by side (each from the same developed flow; `finish`
      # and `stop` find both drivers under the shell); on one, one after the other.
      rl="$bin/driver rl --preset paperSmall --out $runs/out --resume --no-plot"
      local stationary="$rl --config $root/tools/plans/rl-medium-stationary.json --encoder stationary"
      local random="$rl --config $root/tools/plans/rl-medium-random.json --encoder random"
      case "${WORKERS:-1}" in
        1) echo "$stationary && $random" ;;
        2) echo "$stationary & first=\$!; $random & second=\$!; wait \$first; a=\$?; wait \$second; b=\$?; exit \$((a | b))" ;;
        *) echo "campaign: WORKERS=${WORKERS} (allowed for $1: 1, 2)" >&2; exit 2 ;;
      esac ;;
    headroom)
      case "${WORKERS:-2}" in 1 | 2) ;; *) echo "campaign: WORKERS=${WORKERS} (allowed for $1: 1, 2)" >&2; exit 2 ;; esac
      echo "/usr/bin/python3 $root/tools/headroom.py run $runs --driver $bin/driver --workers ${WORKERS:-2}" ;;
    *) echo "campaign: unknown campaign '$1' (known: datasets-paper, perception-paper, tasks-paper, rl-paperSmall, rl-lift-paperSmall, rl-medium-calibration, headroom)" >&2; exit 2 ;;
  esac
}
# Freeze $build's driver and plugin (build/ unless PERCEPTFOAM_BUILD_DIR names another, as in
# tools/test.sh) as this campaign's binaries, labelled with HEAD: only when the sources are HEAD's
# and the build is brought up to date from them (else the label lies), and never a -march=native
# build (session 20: AVX-512 code frozen on one machine stopped with "Illegal instruction" on the
# next).
freeze_binaries() {
  [ -f "$build/CMakeCache.txt" ] || { echo "campaign: $build: build first (tools/test.sh)" >&2; exit 1; }
  local sources="CMakeLists.txt cases driver learning openfoam"
  # shellcheck disable=SC2086 # the paths, one word each
  if ! git diff --quiet HEAD -- $sources; then
    echo "campaign: $sources: changes not in HEAD; commit (or stash) them before $name freezes its binaries" >&2
    exit 1
  fi
  local march
  march=$(sed -n 's/^PERCEPTFOAM_LEARNING_MARCH:STRING=//p' "$build/CMakeCache.txt")
  [ "$march" != native ] || { echo "campaign: $build has PERCEPTFOAM_LEARNING_MARCH=native, which may not run on the next session's CPU: reconfigure with -DPERCEPTFOAM_LEARNING_MARCH=x86-64-v3 before $name freezes its binaries" >&2; exit 1; }
  cmake --build "$build" --target driver perceptFoam -j "$(nproc)"
  mkdir -p "$bin/lib"
  cp "$build/driver/driver" "$bin/" && cp "$build"/lib/*.so "$bin/lib/"
  git rev-parse HEAD > "$bin/REVISION"
  echo "campaign: froze the binaries of $(cat "$bin/REVISION") (PERCEPTFOAM_LEARNING_MARCH=${march:-unset}) into $bin"
}
# A process that runs (a zombie does not: here pid 1 may be slow to reap a killed campaign's shell).
alive() { local state; state=$(ps -o stat= -p "$1" 2>/dev/null) && [ "${state:0:1}" != Z ]; }
campaign_runs() { [ -f "$runs/pid" ] && alive "$(cat "$runs/pid")"; }
cases_of() { find "$runs" -mindepth 2 -maxdepth 3 -name perceptfoam.json -printf '%h\n' 2>/dev/null | sort; }
latest_time() { (cd "$1" && ls -d [0-9]* 2>/dev/null | grep -E '^[0-9.e+-]+$' | while read -r t; do [ -f "$t/U" ] && echo "$t"; done | sort -g | tail -n 1); }
end_time() { /usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['config']['endTime'])" "$1/perceptfoam.json"; }

case "$action" in
  start)
    # tasks-paper fine-tunes perception-paper's encoders: in a fresh checkout, from its pack.
    if [ "$name" = tasks-paper ] && [ ! -d "$root/runs/perception-paper/study" ] &&
       [ -f "$root/data/partial/perception-paper/study.tar.xz" ]; then
      mkdir -p "$root/runs/perception-paper"
      tar -xJf "$root/data/partial/perception-paper/study.tar.xz" -C "$root/runs/perception-paper"
      echo "campaign: unpacked perception-paper's study (its encoders) from its pack"
    fi
    cmd=$(command_of "$name")
    if campaign_runs; then
      echo "campaign: $name runs already (pid $(cat "$runs/pid"))"; exit 0
    fi
    mkdir -p "$runs"
    # The binaries a campaign was frozen with travel with its packs: a fresh checkout runs on
    # with the same ones.
    if [ -f "$partial/bin.tar.xz" ] && [ ! -x "$bin/driver" ]; then
      tar -xJf "$partial/bin.tar.xz" -C "$runs"
      echo "campaign: unpacked the frozen binaries of $(cat "$bin/REVISION")"
    fi
    if [ -f "$partial/study.tar.xz" ] && [ ! -d "$runs/study" ]; then
      echo "campaign: unpacking $partial/study.tar.xz"
      tar -xJf "$partial/study.tar.xz" -C "$runs"
    elif [ "${name#rl-}" != "$name" ] && [ -d "$partial" ] && [ ! -d "$runs/out" ]; then
      for pack in "$partial"/*.tar.xz; do
        [ "$(basename "$pack")" = bin.tar.xz ] && continue
        echo "campaign: unpacking $pack"
        tar -xJf "$pack" -C "$runs"
      done
    elif [ "$name" = datasets-paper ] && [ -d "$partial" ] && [ -z "$(cases_of)" ]; then
      for pack in "$partial"/*.tar.xz; do
        [ "$(basename "$pack")" = bin.tar.xz ] && continue
        echo "campaign: unpacking $pack"
        mkdir -p "$runs/datasets" && tar -xJf "$pack" -C "$runs/datasets"
      done
    fi
    if [ "$name" = headroom ]; then
      # Each flow's runs from their packs; the fixed flow's developed state is rl-paperSmall's.
      for flow in fixed moving; do
        if [ -d "$partial/$flow" ] && [ ! -d "$runs/out/$flow" ]; then
          mkdir -p "$runs/out"
          for pack in "$partial/$flow"/*.tar.xz; do
            echo "campaign: unpacking $pack"
            tar -xJf "$pack" -C "$runs/out"
          done
        fi
      done
      if [ ! -f "$runs/out/fixed/developed/developed.json" ]; then
        mkdir -p "$runs/out/fixed"
        if [ -f "$root/runs/rl-paperSmall/out/developed/developed.json" ]; then
          cp -a "$root/runs/rl-paperSmall/out/developed" "$runs/out/fixed/"
        else
          tar -xJf "$root/data/partial/rl-paperSmall/developed.tar.xz" -C "$runs/out/fixed" --strip-components=1
        fi
        echo "campaign: took rl-paperSmall's developed flow for the fixed flow"
      fi
    fi
    if [ "$name" = rl-lift-paperSmall ]; then
      # The same developed flow and the same binaries as rl-paperSmall, whose references it uses.
      source_runs="$root/runs/rl-paperSmall" source_partial="$root/data/partial/rl-paperSmall"
      borrow_binaries rl-paperSmall
      if [ ! -f "$runs/out/developed/developed.json" ]; then
        mkdir -p "$runs/out"
        if [ -f "$source_runs/out/developed/developed.json" ]; then cp -a "$source_runs/out/developed" "$runs/out/"
        else tar -xJf "$source_partial/developed.tar.xz" -C "$runs"; fi
        echo "campaign: took rl-paperSmall's developed flow"
      fi
    fi
    [ -x "$bin/driver" ] || freeze_binaries
    # Binaries frozen with -march=native on another CPU stop at their first vector instruction
    # (SIGILL, status 132); say so here rather than in the background log.
    status=0
    PERCEPTFOAM_LIB_DIR="$bin/lib" "$bin/driver" --help > /dev/null 2>&1 || status=$?
    [ "$status" -eq 132 ] && { echo "campaign: $bin/driver ($(cat "$bin/REVISION")) uses instructions this CPU lacks (Illegal instruction): rebuild its revision's driver portably (from 4ed7a4d on that is the default; before it: cmake -DPERCEPTFOAM_LEARNING_NATIVE=OFF -DCMAKE_CXX_FLAGS=-march=x86-64-v3, as docs/rl.md says of rl-paperSmall) and put it in $bin" >&2; exit 1; }
    [ "$status" -eq 0 ] || { echo "campaign: $bin/driver --help failed with status $status" >&2; exit 1; }
    if [ "${name#rl-}" != "$name" ] && [ -d "$runs/out" ]; then
      # Where the runs stand now: status says what this leg has made since (for the ledger).
      # shellcheck disable=SC2046 # the plan: one word an arm
      /usr/bin/python3 tools/rl_progress.py "$runs/out" --plan $(ARMS=all rl_plan "$name") \
        --json "$runs/progress-start.json" > /dev/null
    fi
    echo "$(date -u +%FT%TZ) start: $cmd" >> "$runs/history.log"
    PERCEPTFOAM_LIB_DIR="$bin/lib" nohup bash -c "$cmd" >> "$runs/log" 2>&1 &
    echo $! > "$runs/pid"
    echo "campaign: $name started (pid $!, log $runs/log)"
    ;;
  status)
    running="stopped"
    campaign_runs && running="running (pid $(cat "$runs/pid"))"
    echo "campaign $name: $running, binaries $(cat "$bin/REVISION" 2>/dev/null || echo none)"
    for c in $(cases_of); do
      echo "  $(basename "$c"): written t = $(latest_time "$c") of $(end_time "$c")"
    done
    [ -f "$runs/study/study.json" ] && /usr/bin/python3 tools/perception_study.py status "$runs/study" | sed 's/^/  /'
    [ "$name" != headroom ] || /usr/bin/python3 tools/headroom.py status "$runs" | sed 's/^/  /'
    if [ "${name#rl-}" != "$name" ] && [ -d "$runs/out" ]; then
      since=()
      [ -f "$runs/progress-start.json" ] && since=(--since "$runs/progress-start.json" --cores "${WORKERS:-2}")
      # shellcheck disable=SC2046 # the plan: one word an arm
      /usr/bin/python3 tools/rl_progress.py "$runs/out" --plan $(ARMS=all rl_plan "$name") "${since[@]}" | sed 's/^/  /'
    fi
    # A run the queue gave up on (its driver failed) since it last started: it is taken again at
    # the next start.
    [ -f "$runs/log" ] && awk '/^rl_queue: started/ { failed = "" }
      /^rl_queue: .*not taken again/ { failed = failed "  failed: " $0 "\n" }
      END { printf "%s", failed }' "$runs/log"
    # Blind until `analyse`: neither the means a driver prints over every run when it ends nor an
    # episode's mean Cd (the endpoint's parts) is shown, only where each run stands.
    [ -f "$runs/log" ] && grep -v "^rl: [a-z]*: mean Cd over the last" "$runs/log" | tail -n 2 |
      sed -E 's/ mean Cd [^ ]+ std [^ ]+//; s/^/  log: /'
    ;;
  finish)
    # `stop` loses each rl driver's episode in progress (up to ~10 min of solver time on
    # paperSmall). A driver writes its checkpoint, then its line "rl [ARM seed S]: episode N/...":
    # so each driver (and its solver) is stopped as soon as its count of such lines grows (its
    # own: those of the seeds its --seed and --repeats name).
    [ "${name#rl-}" != "$name" ] ||
      { echo "campaign: finish is for the rl campaigns; $name stops at restart points with stop (a study: drain)" >&2; exit 2; }
    campaign_runs || { echo "campaign: $name is not running"; exit 0; }
    pid=$(cat "$runs/pid")
    if tr '\0' ' ' < "/proc/$pid/cmdline" | grep -q "^$bin/driver rl "; then
      drivers=$pid  # the shell ran its one driver in its place
    else
      # The shell (or queue) first, so that it starts no further run (`A && B`, the queue):
      # frozen while its drivers are listed, so that none starts in between.
      kill -STOP "$pid"
      drivers=$(pgrep -P "$pid" -f "$bin/driver rl" || true)
      kill -TERM "$pid" 2>/dev/null || true
      kill -CONT "$pid" 2>/dev/null || true
    fi
    episodes_of() { grep -c "${lines[$1]}" "$runs/log" || true; }
    option() { sed -n "/^--$1\$/{n;p;q}" <<< "$args"; }  # the value of --$1 in a driver's $args
    declare -A arm lines before
    for d in $drivers; do
      args=$(tr '\0' '\n' < "/proc/$d/cmdline")
      first=$(option seed) repeats=$(option repeats)
      first=${first:-0} repeats=${repeats:-1}
      arm[$d]="$(option encoder) seed $first$( [ "$repeats" -eq 1 ] || echo "-$((first + repeats - 1))")"
      lines[$d]="^rl \[$(option encoder) seed \($(seq -s '\|' "$first" $((first + repeats - 1)))\)\]"
      before[$d]=$(episodes_of "$d")
      echo "campaign: $name: ${arm[$d]} (driver $d) stops after its next episode"
    done
    left=$drivers
    while [ -n "$left" ]; do
      waiting=""
      for d in $left; do
        if ! alive "$d"; then
          echo "campaign: ${arm[$d]} (driver $d) ended by itself: $(tail -n 1 "$runs/log")"
        elif [ "$(episodes_of "$d")" -gt "${before[$d]}" ]; then
          # The driver first, then its solver: a solver killed under a live driver is logged in
          # events.jsonl as a failed move of the next episode.
          solvers=$(pgrep -P "$d" || true)
          kill -TERM "$d" 2>/dev/null || true
          for s in $solvers; do kill -TERM "$s" 2>/dev/null || true; done
          echo "campaign: ${arm[$d]} stopped right after $(grep "${lines[$d]}" "$runs/log" | tail -n 1 | cut -d" " -f2-6)"
        else waiting="$waiting $d"; fi
      done
      left=$waiting
      [ -z "$left" ] || sleep "${CAMPAIGN_POLL_S:-5}"
    done
    for d in $drivers; do while alive "$d"; do sleep 0.2; done; done
    echo "$(date -u +%FT%TZ) finish" >> "$runs/history.log"
    echo "campaign: $name finished its episodes in progress (pack it now)"
    ;;
  drain)
    [ -f "$runs/study/study.json" ] || { echo "campaign: $name is not a study (use stop)" >&2; exit 1; }
    touch "$runs/study/drain"
    echo "campaign: $name drains: its running jobs finish, then it ends (status shows them)"
    ;;
  stop)
    [ -f "$runs/pid" ] || { echo "campaign: $name has no pid file"; exit 0; }
    pid=$(cat "$runs/pid")
    # The campaign's shell (or queue) first, so that it starts nothing in place of what stops;
    # then its drivers; then their solvers (each run's checkpoint, or each case's last written
    # time, is its restart point).
    children=$(pgrep -P "$pid" || true)
    kill -TERM "$pid" 2>/dev/null || true
    for child in $children; do kill -TERM "$child" 2>/dev/null || true; done
    for solver in $(pgrep -f overPimpleDyMFoam || true); do
      case "$(readlink "/proc/$solver/cwd" 2>/dev/null)" in "$runs"/*) kill -TERM "$solver" || true ;; esac
    done
    echo "$(date -u +%FT%TZ) stop" >> "$runs/history.log"
    echo "campaign: $name stopped"
    ;;
  pack)
    if campaign_runs; then
      echo "campaign: stop $name first (its latest time folder may be half written)" >&2; exit 1
    fi
    mkdir -p "$partial"
    tar -cJf "$partial/bin.tar.xz" -C "$runs" --sort=name --numeric-owner bin
    echo "campaign: packed the frozen binaries ($(cat "$bin/REVISION")) into $partial/bin.tar.xz"
    if [ -f "$runs/study/study.json" ]; then
      # Results, logs and pretraining checkpoints; not the fine-tuned agents' weights (~1 MB each).
      # (perceive/<run>/ or, for several targets, perceive/<target>/<run>/; '*' stops at '/').
      tar -cJf "$partial/study.tar.xz" -C "$runs" --no-wildcards-match-slash \
        --exclude='study/perceive/*/*_seed*.json' --exclude='study/perceive/*/*/*_seed*.json' \
        --exclude='checkpoint.prev.json' study
      echo "campaign: packed $runs/study into $partial/study.tar.xz ($(du -h "$partial/study.tar.xz" | cut -f1))"
      exit 0
    fi
    if [ "${name#rl-}" != "$name" ]; then
      # Run folders whole (checkpoints, logs, snapshots), each case's two latest states.
      tools/pack_run_folder.sh "$runs/out" "$partial"
      exit 0
    fi
    if [ "$name" = headroom ]; then
      for flow in fixed moving; do
        [ ! -d "$runs/out/$flow" ] || tools/pack_run_folder.sh "$runs/out/$flow" "$partial/$flow"
      done
      exit 0
    fi
    for c in $(cases_of); do
      if [ -f "$c.h5" ]; then
        echo "campaign: $(basename "$c") finished: $c.h5 (copy it and its manifest to data/paper/)"
        continue
      fi
      latest=$(latest_time "$c")
      # Time folders after the last complete one are dropped (a solver stopped mid-write).
      (cd "$c" && for t in $(ls -d [0-9]* | grep -E '^[0-9.e+-]+$'); do
         [ "$(echo "$t > $latest" | bc -l)" = 1 ] && rm -rf "$t"; done; true)
      tools/pack_partial_case.sh "$c" "$partial/$(basename "$c").tar.xz"
    done
    ;;
  analyse)
    # The endpoints, tests and figure (tools/rl_campaign.py, its protocol fixed before the runs:
    # docs/rl.md) with the runs' logs they come from, once every run is finished.
    case "$name" in
      rl-paperSmall) dest="$root/data/rl/campaign" options=() references=() ;;
      rl-lift-paperSmall)
        # Its references are rl-paperSmall's runs, re-scored under the task's metric, read from
        # their logs and manifests as `analyse rl-paperSmall` committed them (the same files as in
        # its packs), so a fresh checkout analyses without unpacking rl-paperSmall.
        dest="$root/data/rl/lift" references=("$root/data/rl/campaign/runs" "random:3 stationary:1")
        # Its endpoint: episodes 41-50, the last fifth of its 50 (docs/rl.md, fixed before the runs).
        options=(--first 41 --last 50 --metric lift_std --references "${references[0]}") ;;
      *) echo "campaign: analyse is for rl-paperSmall and rl-lift-paperSmall (a study: tools/perception_study.py analyse)" >&2; exit 2 ;;
    esac
    # shellcheck disable=SC2086 # the plan: one word an arm
    unfinished() { /usr/bin/python3 tools/rl_progress.py "$1" --plan $2 --unfinished; }  # OUT PLAN
    [ -d "$runs/out" ] || { echo "campaign: $name has no runs ($runs/out)" >&2; exit 1; }
    left=$(unfinished "$runs/out" "$(ARMS=all rl_plan "$name")")
    [ ${#references[@]} -eq 0 ] || left="$left $(unfinished "${references[0]}" "${references[1]}")"
    left=$(echo $left)
    [ -z "$left" ] || { echo "campaign: $name is not finished (arms with runs left: $left; tools/campaign.sh status $name): its endpoints are read once every run is" >&2; exit 1; }
    mkdir -p "$dest"
    /usr/bin/python3 tools/rl_campaign.py "$runs/out" "${options[@]}" --json "$dest/summary.json" --figure "$dest/campaign.png"
    # The first and last episode of each learner's first seed, and its vorticity and surface
    # pressure early and late in training (its snapshots; OpenFOAM's postProcess).
    /usr/bin/python3 tools/plot_rl.py "$runs/out"
    for figure in trajectories.png snapshots.png; do
      [ ! -f "$runs/out/$figure" ] || cp "$runs/out/$figure" "$dest/"
    done
    for run in "$runs"/out/*-seed*/; do
      mkdir -p "$dest/runs/$(basename "$run")"
      cp "$run"/log.jsonl "$run"/trajectory.jsonl "$run"/manifest.json "$dest/runs/$(basename "$run")/"
    done
    echo "campaign: wrote $dest (summary.json, campaign.png, trajectories.png, snapshots.png, runs/: each run's logs and manifest); next: /usr/bin/python3 tools/make_results_doc.py, then commit $dest and docs/results.md"
    ;;
  *) echo "usage: campaign.sh start|status|finish|drain|stop|pack|analyse NAME" >&2; exit 2 ;;
esac
