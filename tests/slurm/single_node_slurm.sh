#!/usr/bin/env bash
# A throw-away single-node Slurm on this machine, for tests (issue 18):
# munged, slurmctld and slurmd from Debian's slurm-wlm and munge packages,
# every file (configuration, state, spool, logs, munge socket) in one folder.
#
#   tests/slurm/single_node_slurm.sh start DIR   # then: export SLURM_CONF=DIR/slurm.conf
#   tests/slurm/single_node_slurm.sh stop DIR    # stops the daemons by their saved pids
#
# Needs root (slurmd runs job steps as their users) and no systemd. The node
# is this machine's short hostname, reached at 127.0.0.1, advertised with
# GTGEN_SLURM_CPUS CPUs (default 4, more than the machine may have:
# SlurmdParameters=config_overrides) in one partition `debug`. Jobs are killed
# GTGEN_SLURM_KILL_WAIT seconds (default 10) after their SIGTERM (KillWait).
# The ports are GTGEN_SLURM_PORT and the next one (default 6817, 6818).
# See /work/shared/slurm-single-node.md for what was found by trying.
set -euo pipefail

cmd=${1:-}
DIR=${2:-}
[[ -n $DIR ]] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }
CPUS=${GTGEN_SLURM_CPUS:-4}
KILL_WAIT=${GTGEN_SLURM_KILL_WAIT:-10}
PORT=${GTGEN_SLURM_PORT:-6817}
START_TIMEOUT_S=30

die() { echo "single-node-slurm: $*" >&2; exit 1; }

# True if pid $1 is alive and not a zombie (killed daemons linger as zombies here).
live() {
  local pid=$1 state
  [[ -n $pid && -e /proc/$pid/stat ]] || return 1
  state=$(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null) || return 1
  [[ $state != Z && -n $state ]]
}

stop_pidfile() {
  local f=$1 pid i
  [[ -f $f ]] || return 0
  pid=$(tr -d '[:space:]' <"$f")
  if live "$pid"; then
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < 50; i++)); do live "$pid" || break; sleep 0.1; done
    live "$pid" && kill -KILL "$pid" 2>/dev/null || true
  fi
  rm -f "$f"
}

cmd_stop() {
  [[ -d $DIR ]] || return 0
  stop_pidfile "$DIR/slurmd.pid"
  stop_pidfile "$DIR/slurmctld.pid"
  stop_pidfile "$DIR/munged.pid"
  # Job steps of a killed slurmd (slurmstepd) are killed with it; say if not.
  return 0
}

cmd_start() {
  [[ $(id -u) -eq 0 ]] || die "needs root (slurmd starts job steps as their users)"
  local b
  for b in munged munge slurmctld slurmd sbatch scontrol sinfo; do
    command -v "$b" >/dev/null || [[ -x /usr/sbin/$b ]] ||
      die "no $b: install slurm-wlm and munge (scripts/install-deps.sh)"
  done
  [[ -r /etc/munge/munge.key ]] || die "no /etc/munge/munge.key (the munge package makes it)"
  mkdir -p "$DIR"
  DIR=$(cd "$DIR" && pwd)
  chmod 755 "$DIR"
  local node
  node=$(hostname -s)

  # munged as the munge user, on its own socket in DIR.
  mkdir -p "$DIR/munge"
  chown munge:munge "$DIR/munge"
  chmod 755 "$DIR/munge"  # the socket needs execute permission for all
  setsid runuser -u munge -- /usr/sbin/munged -F --socket="$DIR/munge/munge.socket" \
    --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" \
    --seed-file="$DIR/munge/munged.seed" </dev/null >"$DIR/munged.out" 2>&1 &
  echo $! >"$DIR/munged.pid"
  local i
  for ((i = 0; i < START_TIMEOUT_S * 10; i++)); do
    munge -n --socket="$DIR/munge/munge.socket" 2>/dev/null |
      unmunge --socket="$DIR/munge/munge.socket" >/dev/null 2>&1 && break
    live "$(<"$DIR/munged.pid")" || { cat "$DIR/munged.out" >&2; die "munged exited"; }
    sleep 0.1
  done
  ((i < START_TIMEOUT_S * 10)) || die "munged did not answer within ${START_TIMEOUT_S}s"

  mkdir -p "$DIR/state" "$DIR/spool" "$DIR/log"
  cat >"$DIR/slurm.conf" <<EOF
ClusterName=gtgen-test
SlurmctldHost=localhost
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$DIR/munge/munge.socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
MailProg=/bin/true
SlurmdParameters=config_overrides
KillWait=$KILL_WAIT
MinJobAge=300
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/log/slurmctld.pidfile
SlurmdPidFile=$DIR/log/slurmd.pidfile
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
NodeName=$node NodeHostname=$node NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=4000 State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF=$DIR/slurm.conf
  setsid /usr/sbin/slurmctld -D -i -f "$SLURM_CONF" </dev/null >"$DIR/slurmctld.out" 2>&1 &
  echo $! >"$DIR/slurmctld.pid"
  for ((i = 0; i < START_TIMEOUT_S * 10; i++)); do
    scontrol ping 2>/dev/null | grep -q UP && break
    live "$(<"$DIR/slurmctld.pid")" || { tail -5 "$DIR/log/slurmctld.log" >&2; die "slurmctld exited"; }
    sleep 0.1
  done
  ((i < START_TIMEOUT_S * 10)) || die "slurmctld not UP within ${START_TIMEOUT_S}s"
  setsid /usr/sbin/slurmd -D -N "$node" -f "$SLURM_CONF" </dev/null >"$DIR/slurmd.out" 2>&1 &
  echo $! >"$DIR/slurmd.pid"
  local state=
  for ((i = 0; i < START_TIMEOUT_S * 10; i++)); do
    state=$(sinfo -h -n "$node" -o %T 2>/dev/null || true)
    [[ $state == idle ]] && break
    live "$(<"$DIR/slurmd.pid")" || { tail -5 "$DIR/log/slurmd.log" >&2; die "slurmd exited"; }
    sleep 0.1
  done
  [[ $state == idle ]] || die "node $node is '$state', not idle, after ${START_TIMEOUT_S}s"
  echo "single-node-slurm: node $node idle ($CPUS CPUs); export SLURM_CONF=$SLURM_CONF"
}

case $cmd in
  start) cmd_start ;;
  stop) cmd_stop ;;
  *) echo "usage: $0 start|stop DIR" >&2; exit 2 ;;
esac
