#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, for the slurm executor's tests and for trying
# `--executor slurm` without a cluster (Debian's slurm-wlm + munge; needs root).
#
#   tools/slurm-local.sh start    start munged, slurmctld and slurmd (idempotent); prints SLURM_CONF
#   tools/slurm-local.sh status   exit 0 when the node answers (sinfo) and is idle/mixed/allocated
#   tools/slurm-local.sh stop     stop the daemons started here
#
# Everything lives under $PERCEPTFOAM_SLURM_DIR (default /tmp/perceptfoam-slurm): slurm.conf, the
# state and spool folders, the logs. Clients find the cluster through SLURM_CONF=<dir>/slurm.conf.
set -euo pipefail
dir="${PERCEPTFOAM_SLURM_DIR:-/tmp/perceptfoam-slurm}"
conf="$dir/slurm.conf"
host=$(hostname -s)
cpus=$(nproc)
export SLURM_CONF="$conf"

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
  if ! pgrep -x munged >/dev/null; then runuser -u munge -- /usr/sbin/munged; fi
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
  pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld -f "$conf"
  pgrep -x slurmd >/dev/null || /usr/sbin/slurmd -f "$conf"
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
  for d in slurmd slurmctld; do pkill -x "$d" 2>/dev/null || true; done
  echo "slurm-local: stopped"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) node_up ;;
  *) echo "usage: $0 start|status|stop" >&2; exit 2 ;;
esac
