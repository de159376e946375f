#!/usr/bin/env bash
# The coordinator as a long-lived service in its own Slurm job
# (deploy/slurm/README.md, "Service and worker arrays"): it serves until the
# job is cancelled or reaches its time limit; worker arrays
# (gtgen-workers.sbatch) join it, and `gtgen submit` from any node queues jobs.
#
#   GTGEN_DB=/scratch/$USER/gtgen.db sbatch --time=7-00:00:00 deploy/slurm/gtgen-coordinator.sbatch
#
# Environment:
#   GTGEN_DB            the SQLite database (required; on a file system with working locks)
#   GTGEN_BIN           folder of gtgen-coordinator (default: from PATH)
#   GTGEN_TOKEN_FILE    bearer token (default $GTGEN_DB.token, made with mode 0600 if absent)
#   GTGEN_PORT          port (default 50051; 0: any free port)
#   GTGEN_ADDRESS_FILE  where HOST:PORT is written for workers and clients (default $GTGEN_DB.address)
#   GTGEN_COORDINATOR_FLAGS  more gtgen-coordinator flags (e.g. --lease-ms 60000)
# On scancel it leases nothing more and waits up to GTGEN_DRAIN_MS (default
# 25000) for leased tasks to come back, then stops; started again on the same
# database it carries on where it was.
#SBATCH --job-name=gtgen-coordinator
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=gtgen-coordinator-%j.out
set -euo pipefail

die() { echo "gtgen-coordinator.sbatch: $*" >&2; exit 1; }
[[ -n ${SLURM_JOB_ID:-} ]] || die "not in a Slurm job: submit with sbatch"
[[ -n ${GTGEN_DB:-} ]] || die "GTGEN_DB: not set (the SQLite database file to use)"
if [[ -n ${GTGEN_BIN:-} ]]; then BIN=$GTGEN_BIN; else
  BIN=$(dirname "$(command -v gtgen-coordinator || echo /nonexistent/x)"); fi
[[ -x $BIN/gtgen-coordinator ]] || die "GTGEN_BIN: no $BIN/gtgen-coordinator"
DB=$(realpath -m "$GTGEN_DB")
mkdir -p "$(dirname "$DB")"
TOKEN=${GTGEN_TOKEN_FILE:-$DB.token}
if [[ ! -s $TOKEN ]]; then
  (umask 077 && od -An -tx1 -N32 /dev/urandom | tr -d ' \n' >"$TOKEN")
  echo "gtgen-coordinator.sbatch: made the token file $TOKEN"
fi
ADDRESS_FILE=${GTGEN_ADDRESS_FILE:-$DB.address}
read -r -a FLAGS <<<"${GTGEN_COORDINATOR_FLAGS:-}"
FIRST_NODE=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
HOST=$(scontrol show node -o "$FIRST_NODE" | tr ' ' '\n' | sed -n 's/^NodeAddr=//p')
HOST=${HOST:-$FIRST_NODE}
PORT_FILE=$ADDRESS_FILE.port
rm -f "$PORT_FILE" "$ADDRESS_FILE"

"$BIN/gtgen-coordinator" --db "$DB" --listen "0.0.0.0:${GTGEN_PORT:-50051}" \
  --port-file "$PORT_FILE" --token-file "$TOKEN" --drain-ms "${GTGEN_DRAIN_MS:-25000}" \
  ${FLAGS[@]+"${FLAGS[@]}"} &
PID=$!
# Slurm sends SIGTERM to the coordinator itself; this shell only waits for it.
trap 'wait "$PID"; rm -f "$ADDRESS_FILE" "$PORT_FILE"; exit 143' TERM INT
for ((i = 0; i < 600; i++)); do
  [[ -s $PORT_FILE ]] && break
  kill -0 "$PID" 2>/dev/null || die "gtgen-coordinator exited (see this job's output)"
  sleep 0.1
done
[[ -s $PORT_FILE ]] || die "gtgen-coordinator did not start within 60 s"
echo "$HOST:$(tr -d '[:space:]' <"$PORT_FILE")" >"$ADDRESS_FILE.tmp"
mv "$ADDRESS_FILE.tmp" "$ADDRESS_FILE"
echo "gtgen-coordinator.sbatch: serving on $(<"$ADDRESS_FILE") (node $FIRST_NODE, db $DB); address in $ADDRESS_FILE"
rc=0
wait "$PID" || rc=$?
rm -f "$ADDRESS_FILE" "$PORT_FILE"
exit $rc
