#!/usr/bin/env bash
# Workers that join a running coordinator (deploy/slurm/README.md, "Service
# and worker arrays"); submit as an array, each element one or more workers:
#
#   GTGEN_ADDRESS_FILE=/scratch/$USER/gtgen.db.address GTGEN_TOKEN_FILE=/scratch/$USER/gtgen.db.token \
#     sbatch --array=1-16 deploy/slurm/gtgen-workers.sbatch
#
# Environment:
#   GTGEN_COORDINATOR   HOST:PORT of the coordinator, or
#   GTGEN_ADDRESS_FILE  a file holding it (gtgen-coordinator.sbatch writes $GTGEN_DB.address)
#   GTGEN_TOKEN_FILE    the coordinator's (worker) token file (required unless it has none: set it empty)
#   GTGEN_BIN           folder of gtgen-worker (default: from PATH)
#   GTGEN_IDLE_EXIT_S   a worker stops after this long without a task (default 60; 0: never)
#   GTGEN_STOP_GRACE_S  on SIGTERM, time for running solves to finish (default 20, below KillWait)
#   GTGEN_WORKER_FLAGS  more gtgen-worker flags
# scancel of the array (or its time limit): each worker gives back the tasks
# it has not started and finishes or gives back the running ones, so the next
# array carries on with nothing lost and nothing solved twice.
#SBATCH --job-name=gtgen-workers
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=gtgen-workers-%A_%a.out
set -euo pipefail

die() { echo "gtgen-workers.sbatch: $*" >&2; exit 1; }
[[ -n ${SLURM_JOB_ID:-} ]] || die "not in a Slurm job: submit with sbatch"
if [[ -n ${GTGEN_BIN:-} ]]; then BIN=$GTGEN_BIN; else
  BIN=$(dirname "$(command -v gtgen-worker || echo /nonexistent/x)"); fi
[[ -x $BIN/gtgen-worker ]] || die "GTGEN_BIN: no $BIN/gtgen-worker"
ADDRESS=${GTGEN_COORDINATOR:-}
if [[ -z $ADDRESS ]]; then
  [[ -n ${GTGEN_ADDRESS_FILE:-} ]] || die "set GTGEN_COORDINATOR (HOST:PORT) or GTGEN_ADDRESS_FILE"
  for ((i = 0; i < 600; i++)); do [[ -s $GTGEN_ADDRESS_FILE ]] && break; sleep 0.1; done
  [[ -s $GTGEN_ADDRESS_FILE ]] || die "GTGEN_ADDRESS_FILE: $GTGEN_ADDRESS_FILE empty or absent (is the coordinator running?)"
  ADDRESS=$(tr -d '[:space:]' <"$GTGEN_ADDRESS_FILE")
fi
[[ -v GTGEN_TOKEN_FILE ]] || die "GTGEN_TOKEN_FILE: not set (the coordinator's token file; set it empty for none)"
TOKEN_FLAGS=()
[[ -n $GTGEN_TOKEN_FILE ]] && TOKEN_FLAGS=(--token-file "$GTGEN_TOKEN_FILE")
read -r -a FLAGS <<<"${GTGEN_WORKER_FLAGS:-}"
CPUS=${SLURM_CPUS_PER_TASK:-1}
echo "gtgen-workers.sbatch: job ${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}_${SLURM_ARRAY_TASK_ID:-0}: $SLURM_NTASKS workers for $ADDRESS"
# srun forwards the SIGTERM of scancel to the workers (they also get their
# own); its exit waits for them.
exec srun --ntasks="$SLURM_NTASKS" --cpus-per-task="$CPUS" --kill-on-bad-exit=0 \
  "$BIN/gtgen-worker" --coordinator "$ADDRESS" ${TOKEN_FLAGS[@]+"${TOKEN_FLAGS[@]}"} \
  --threads 1 --nominal-threads "$CPUS" --stop-grace-s "${GTGEN_STOP_GRACE_S:-20}" \
  --idle-exit-s "${GTGEN_IDLE_EXIT_S:-60}" ${FLAGS[@]+"${FLAGS[@]}"}
