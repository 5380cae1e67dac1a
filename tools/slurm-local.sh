#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, for the slurm executor's tests and for trying
# `--executor slurm` without a cluster (Debian's slurm-wlm + munge; needs root).
#
#   tools/slurm-local.sh start    start munged, slurmctld and slurmd (idempotent); prints SLURM_CONF
#   tools/slurm-local.sh status   exit 0 when the node answers (sinfo) and is idle/mixed/allocated
#   tools/slurm-local.sh stop     stop the daemons started here
#
# With `--record FILE`, start lists in FILE the daemons it started itself (a name a line; none
# when the cluster was already running), and `stop --record FILE` stops those and only those, then
# removes FILE: the test suite's fixture (tests/slurm) leaves a cluster it found running as it was.
# Entries of an earlier start whose daemon still runs (a suite interrupted before its cleanup) are
# kept, so the next stop ends them too.
#
# Everything lives under $PERCEPTFOAM_SLURM_DIR (default /tmp/perceptfoam-slurm): slurm.conf, the
# state and spool folders, the logs. Clients find the cluster through SLURM_CONF=<dir>/slurm.conf.
set -euo pipefail
dir="${PERCEPTFOAM_SLURM_DIR:-/tmp/perceptfoam-slurm}"
conf="$dir/slurm.conf"
host=$(hostname -s)
cpus=$(nproc)
export SLURM_CONF="$conf"

record=""
if [ "${2:-}" = --record ]; then
  record="${3:?slurm-local: --record needs a file}"
elif [ -n "${2:-}" ]; then
  echo "usage: $0 start|status|stop [--record FILE]" >&2
  exit 2
fi

# The daemon `name` still runs as `pid` (not a reused pid of another program).
alive() { [ "$(cat "/proc/$2/comm" 2>/dev/null)" = "$1" ]; }

# The pid of the daemon `name` from its pid file (written once it has daemonized: its pid right
# after the launch is not yet the daemon's); fails when that daemon does not run.
pid_of() {
  local file pid
  case "$1" in
    munged) file=/run/munge/munged.pid ;;
    *) file="$dir/$1.pid" ;;
  esac
  pid=$(cat "$file" 2>/dev/null) && alive "$1" "$pid" && echo "$pid"
}

# The daemon `name` is launched by this call: listed in the record.
launched() { [ -z "$record" ] || echo "$1" >>"$record"; }

node_up() { sinfo -h -N -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed|allocated|completing)'; }

start() {
  for tool in sbatch slurmctld slurmd munged; do
    command -v "$tool" >/dev/null || [ -x "/usr/sbin/$tool" ] || {
      echo "slurm-local: $tool not found; install Debian's slurm-wlm and munge (tools/install-deps.sh)" >&2
      exit 1
    }
  done
  if [ "$(id -u)" != 0 ]; then echo "slurm-local: needs root (munged and slurmd)" >&2; exit 1; fi
  mkdir -p "$dir"/{state,spool,log} /run/munge /var/log/munge /var/lib/munge
  # munge: a key and the daemon, as the munge user
  [ -s /etc/munge/munge.key ] || /usr/sbin/mungekey --create --force 2>/dev/null ||
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge
  chmod 0700 /etc/munge; chmod 0400 /etc/munge/munge.key
  if [ -n "$record" ]; then
    mkdir -p "$(dirname "$record")"
    kept=""
    if [ -f "$record" ]; then
      while read -r name; do
        if [ -n "$name" ] && pid_of "$name" >/dev/null; then kept+="$name"$'\n'; fi
      done <"$record"
    fi
    printf '%s' "$kept" >"$record"
  fi
  if ! pgrep -x munged >/dev/null; then launched munged; runuser -u munge -- /usr/sbin/munged; fi
  cat >"$conf" <<EOF
# written by tools/slurm-local.sh: one node, this machine
ClusterName=perceptfoam
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
MpiDefault=none
KillWait=10
MinJobAge=600
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  if ! pgrep -x slurmctld >/dev/null; then launched slurmctld; /usr/sbin/slurmctld -f "$conf"; fi
  if ! pgrep -x slurmd >/dev/null; then launched slurmd; /usr/sbin/slurmd -f "$conf"; fi
  for _ in $(seq 60); do
    if node_up; then
      echo "slurm-local: node $host up ($cpus CPUs); export SLURM_CONF=$conf"
      return 0
    fi
    scontrol update NodeName="$host" State=RESUME >/dev/null 2>&1 || true
    sleep 1
  done
  echo "slurm-local: the node did not come up; logs in $dir/log" >&2
  sinfo >&2 || true
  exit 1
}

stop() {
  if [ -z "$record" ]; then
    for d in slurmd slurmctld; do pkill -x "$d" 2>/dev/null || true; done
    echo "slurm-local: stopped"
    return 0
  fi
  if [ ! -f "$record" ]; then
    echo "slurm-local: no $record (start --record did not run): nothing to stop"
    return 0
  fi
  # The last started first: slurmd, slurmctld, then munged (the others authenticate through it).
  local entries name pid stopped="" left=""
  entries=$(tac "$record")
  while read -r name; do
    [ -n "$name" ] || continue
    pid=$(pid_of "$name") || continue
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 150); do alive "$name" "$pid" || break; sleep 0.2; done
    if alive "$name" "$pid"; then kill -KILL "$pid" 2>/dev/null || true; sleep 1; fi
    if alive "$name" "$pid"; then left+=" $name ($pid)"; else stopped+=" $name ($pid)"; fi
  done <<<"$entries"
  if [ -n "$left" ]; then
    echo "slurm-local: still running after SIGTERM and SIGKILL:$left (listed in $record)" >&2
    exit 1
  fi
  rm -f "$record"
  if [ -n "$stopped" ]; then
    echo "slurm-local: stopped$stopped"
  else
    echo "slurm-local: nothing to stop (the daemons were running before start, or are gone)"
  fi
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) node_up ;;
  *) echo "usage: $0 start|status|stop [--record FILE]" >&2; exit 2 ;;
esac
