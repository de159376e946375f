#!/usr/bin/env bash
# One gain table in one Slurm allocation (deploy/slurm/README.md): the
# coordinator on the allocation's first node, one gtgen-worker per task
# (srun), the job submitted (or resumed), the table exported, everything
# stopped.
#
#   GTGEN_DB=/scratch/$USER/f4.db sbatch --ntasks=8 deploy/slurm/gtgen-job.sbatch \
#       --aircraft f4 --grid 40              # the options of `gtgen submit`
#
# Environment (sbatch passes the submitting shell's environment on):
#   GTGEN_DB           the SQLite database (required; on a file system with working locks,
#                      e.g. the site's scratch; created if absent)
#   GTGEN_BIN          folder of gtgen, gtgen-coordinator, gtgen-worker (default: from PATH)
#   GTGEN_TOKEN_FILE   bearer token of coordinator and workers (default $GTGEN_DB.token,
#                      made with mode 0600 if absent)
#   GTGEN_PORT         coordinator port on the first node (default 0: any free port)
#   GTGEN_OUT          the table document written at the end (default $GTGEN_DB.job-ID.json)
#   GTGEN_LOG_DIR      coordinator and worker logs (default $SLURM_SUBMIT_DIR/gtgen-logs-$SLURM_JOB_ID)
#   GTGEN_WORKER_FLAGS, GTGEN_COORDINATOR_FLAGS   more flags for each
# Resuming: the job id is kept in $GTGEN_DB.job. Submitted again with the same
# GTGEN_DB (after scancel or the time limit) the script carries on with that
# job if it is not finished; with no options it only exports a finished one.
# Stopping: on the job's end or scancel every process gets SIGTERM; workers
# give back the tasks they have not started and finish (or give back) the
# running ones within --stop-grace-s; the coordinator leases nothing more and
# waits for them (--drain-ms). Keep both below Slurm's KillWait (default 30 s).
#SBATCH --job-name=gtgen
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=1
#SBATCH --output=gtgen-%j.out
set -euo pipefail

STOP_GRACE_S=${GTGEN_STOP_GRACE_S:-20}
DRAIN_MS=${GTGEN_DRAIN_MS:-25000}
START_TIMEOUT_S=60

say() { echo "gtgen-job: $(date +%T) $*"; }
die() { echo "gtgen-job: $*" >&2; exit 1; }

[[ -n ${SLURM_JOB_ID:-} ]] || die "not in a Slurm job: submit with sbatch"
[[ -n ${GTGEN_DB:-} ]] || die "GTGEN_DB: not set (the SQLite database file to use)"
if [[ -n ${GTGEN_BIN:-} ]]; then
  BIN=$GTGEN_BIN
else
  BIN=$(dirname "$(command -v gtgen-coordinator || echo /nonexistent/x)")
fi
for b in gtgen gtgen-coordinator gtgen-worker; do
  [[ -x $BIN/$b ]] || die "GTGEN_BIN: no $BIN/$b (set GTGEN_BIN to the folder of the gtgen programs)"
done
DB=$(realpath -m "$GTGEN_DB")
mkdir -p "$(dirname "$DB")"
TOKEN=${GTGEN_TOKEN_FILE:-$DB.token}
if [[ ! -s $TOKEN ]]; then
  (umask 077 && od -An -tx1 -N32 /dev/urandom | tr -d ' \n' >"$TOKEN")
  say "made the token file $TOKEN"
fi
LOG_DIR=${GTGEN_LOG_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/gtgen-logs-$SLURM_JOB_ID}
mkdir -p "$LOG_DIR"
read -r -a WORKER_FLAGS <<<"${GTGEN_WORKER_FLAGS:-}"
read -r -a COORDINATOR_FLAGS <<<"${GTGEN_COORDINATOR_FLAGS:-}"
export GTGEN_TOKEN_FILE=$TOKEN

# The coordinator runs here, in the batch step, on the allocation's first
# node; workers reach it at that node's address as Slurm knows it (NodeAddr,
# which is the node name unless the site set another).
FIRST_NODE=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
HOST=$(scontrol show node -o "$FIRST_NODE" | tr ' ' '\n' | sed -n 's/^NodeAddr=//p')
HOST=${HOST:-$FIRST_NODE}
RUN_DIR=$LOG_DIR/run
mkdir -p "$RUN_DIR"
rm -f "$RUN_DIR/port"

COORDINATOR_PID=
WORKERS_PID=
WORKERS_STEP=
WATCH_PID=
stop_all() {
  # SIGTERM to the workers' step (not to srun: srun would SIGKILL its tasks).
  # Duplicate SIGTERMs are harmless: workers and coordinator act on the first.
  if [[ -n $WORKERS_PID ]] && kill -0 "$WORKERS_PID" 2>/dev/null; then
    if [[ -n ${WORKERS_STEP:-} ]]; then
      scancel --signal=TERM "$SLURM_JOB_ID.$WORKERS_STEP" 2>/dev/null || true
    else
      kill -TERM "$WORKERS_PID" 2>/dev/null || true
    fi
    wait "$WORKERS_PID" 2>/dev/null || true
  fi
  if [[ -n $COORDINATOR_PID ]] && kill -0 "$COORDINATOR_PID" 2>/dev/null; then
    kill -TERM "$COORDINATOR_PID" 2>/dev/null || true
    wait "$COORDINATOR_PID" 2>/dev/null || true
  fi
  rm -f "$DB.address"
}
on_term() {
  trap - TERM INT
  say "stop signal: workers give back or finish their tasks, the coordinator drains"
  [[ -n $WATCH_PID ]] && kill "$WATCH_PID" 2>/dev/null || true
  stop_all
  say "stopped; submit this script again with GTGEN_DB=$DB to resume job ${JOB:-?}"
  exit 143
}
trap on_term TERM INT
trap stop_all EXIT

"$BIN/gtgen-coordinator" --db "$DB" --listen "0.0.0.0:${GTGEN_PORT:-0}" \
  --port-file "$RUN_DIR/port" --token-file "$TOKEN" --drain-ms "$DRAIN_MS" \
  ${COORDINATOR_FLAGS[@]+"${COORDINATOR_FLAGS[@]}"} >"$LOG_DIR/coordinator.log" 2>&1 &
COORDINATOR_PID=$!
for ((i = 0; i < START_TIMEOUT_S * 10; i++)); do
  [[ -s $RUN_DIR/port ]] && break
  kill -0 "$COORDINATOR_PID" 2>/dev/null || { tail -5 "$LOG_DIR/coordinator.log" >&2; die "the coordinator exited; log $LOG_DIR/coordinator.log"; }
  sleep 0.1
done
[[ -s $RUN_DIR/port ]] || die "the coordinator did not start within ${START_TIMEOUT_S}s"
ADDRESS=$HOST:$(tr -d '[:space:]' <"$RUN_DIR/port")
echo "$ADDRESS" >"$DB.address"
export GTGEN_COORDINATOR=$ADDRESS
say "coordinator on $ADDRESS (node $FIRST_NODE, db $DB, log $LOG_DIR/coordinator.log)"

# The job: the one this database's script was making (resume), or a new one.
JOB=
if [[ -s $DB.job ]]; then
  JOB=$(tr -d '[:space:]' <"$DB.job")
  state=$("$BIN/gtgen" status "$JOB" --json | sed -n 's/.*"state": *"\([A-Z]*\)".*/\1/p' | head -n 1)
  case $state in
    QUEUED | RUNNING) say "resuming job $JOB ($state)" ;;
    DONE) if (($# == 0)); then say "job $JOB is DONE already"; else JOB=; fi ;;
    *) (($# > 0)) || die "job $JOB is ${state:-unknown} and no options were given for a new one"; JOB= ;;
  esac
fi
if [[ -z $JOB ]]; then
  (($# > 0)) || die "no job to make: give the options of 'gtgen submit' (e.g. --aircraft f4 --grid 40)"
  JOB=$("$BIN/gtgen" submit "$@" --json | sed -n 's/.*"job_id": *"\([^"]*\)".*/\1/p')
  [[ -n $JOB ]] || die "gtgen submit $* gave no job id"
  echo "$JOB" >"$DB.job"
  say "submitted job $JOB: gtgen submit $*"
fi

# One worker per task, each on its task's CPUs.
CPUS=${SLURM_CPUS_PER_TASK:-1}
srun --ntasks="$SLURM_NTASKS" --cpus-per-task="$CPUS" --kill-on-bad-exit=0 \
  --output="$LOG_DIR/worker-%t.log" \
  "$BIN/gtgen-worker" --coordinator "$ADDRESS" --token-file "$TOKEN" --threads 1 \
  --nominal-threads "$CPUS" --stop-grace-s "$STOP_GRACE_S" \
  ${WORKER_FLAGS[@]+"${WORKER_FLAGS[@]}"} &
WORKERS_PID=$!
# The workers' step id (the job's only srun step), to signal its tasks.
for ((i = 0; i < 100; i++)); do
  WORKERS_STEP=$(squeue -h -s -j "$SLURM_JOB_ID" -o %i 2>/dev/null | sed -n "s/^$SLURM_JOB_ID\.\([0-9]*\)$/\1/p" | head -n 1)
  [[ -n $WORKERS_STEP ]] && break
  sleep 0.1
done
say "$SLURM_NTASKS workers started as step ${WORKERS_STEP:-?} (logs $LOG_DIR/worker-*.log)"

# Wait in the background, so that a stop signal is handled at once.
"$BIN/gtgen" watch "$JOB" >"$LOG_DIR/watch.log" 2>&1 &
WATCH_PID=$!
rc=0
wait "$WATCH_PID" || rc=$?
WATCH_PID=
final=$("$BIN/gtgen" status "$JOB" --json | sed -n 's/.*"state": *"\([A-Z]*\)".*/\1/p' | head -n 1)
if [[ $final == DONE ]]; then
  OUT=${GTGEN_OUT:-$DB.job-$JOB.json}
  "$BIN/gtgen" export "$JOB" --format json --out "$OUT"
  say "job $JOB DONE; table in $OUT"
  rc=0
else
  say "job $JOB ended ${final:-unknown} (gtgen watch exit $rc); see $LOG_DIR"
  rc=1
fi
stop_all
trap - EXIT
exit $rc
