#!/usr/bin/env bash
# Bounded load test of the local two-worker cluster (issue 4; not part of ctest).
#
#   deploy/load-test.sh [CLIENTS (default 50)] [SECONDS (default 30)]
#
# On a fresh local cluster (deploy/local-cluster.sh, free loopback port, temp
# dir): submits a small F-4 job (grid 6) and waits for it to finish, then
# submits a default F-4 job and, while it runs on the two workers, runs
# gtgen-load-driver: CLIENTS concurrent clients, each on its own channel,
# QueryGains of the finished job, GetJob of the running one every 4th round,
# one client in five also holding a WatchJob stream, for SECONDS seconds.
# Prints the driver's JSON line (query latency median/p99, errors); exit 0
# only if there was no error. The running job is cancelled and the cluster
# stopped at the end, whatever happens.
# Environment: GTGEN_BUILD_DIR (default build), GTGEN_LOAD_DIR (default a new
# temp dir, removed at the end unless GTGEN_LOAD_KEEP=1).
set -euo pipefail

CLIENTS=${1:-50}
SECONDS_RUN=${2:-30}
HERE=$(cd "$(dirname "$0")" && pwd)
BUILD=${GTGEN_BUILD_DIR:-build}
BUILD=$(cd "$BUILD" && pwd)
GTGEN=$BUILD/client/gtgen
DRIVER=$BUILD/tests/faults/gtgen-load-driver
DIR=${GTGEN_LOAD_DIR:-$(mktemp -d /tmp/gtgen_load_XXXXXX)}
SMALL_JOB_TIMEOUT_S=300

die() { echo "load-test: $*" >&2; exit 1; }
[[ -x $GTGEN ]] || die "no $GTGEN (build first, or set GTGEN_BUILD_DIR)"
[[ -x $DRIVER ]] || die "no $DRIVER (cmake --build $BUILD --target gtgen-load-driver)"
((CLIENTS >= 1 && CLIENTS <= 500)) || die "CLIENTS must be in [1, 500]"
((SECONDS_RUN >= 1 && SECONDS_RUN <= 600)) || die "SECONDS must be in [1, 600]"

export GTGEN_CLUSTER_DIR=$DIR GTGEN_BUILD_DIR=$BUILD GTGEN_PORT=0
RUNNING_JOB=
cleanup() {
  if [[ -n $RUNNING_JOB && -s $DIR/address ]]; then
    timeout 10 "$GTGEN" cancel "$RUNNING_JOB" >/dev/null 2>&1 || true
  fi
  bash "$HERE/local-cluster.sh" stop >/dev/null 2>&1 || true
  if [[ ${GTGEN_LOAD_KEEP:-0} != 1 ]]; then rm -rf "$DIR"; else echo "load-test: kept $DIR" >&2; fi
}
trap cleanup EXIT

bash "$HERE/local-cluster.sh" start >&2
export GTGEN_COORDINATOR=$(<"$DIR/address")

json_field() { python3 -c "import json,sys; print(json.load(sys.stdin)[sys.argv[1]])" "$1"; }

SMALL_JOB=$("$GTGEN" submit --aircraft f4 --grid 6 --json | json_field job_id)
echo "load-test: small job $SMALL_JOB (grid 6) submitted; waiting for DONE" >&2
state=
for ((i = 0; i < SMALL_JOB_TIMEOUT_S; i++)); do
  state=$("$GTGEN" status "$SMALL_JOB" --json | json_field state)
  [[ $state == DONE || $state == FAILED || $state == CANCELLED ]] && break
  sleep 1
done
[[ $state == DONE ]] || die "small job $SMALL_JOB: $state after ${SMALL_JOB_TIMEOUT_S}s"

RUNNING_JOB=$("$GTGEN" submit --aircraft f4 --json | json_field job_id)
echo "load-test: default job $RUNNING_JOB submitted; waiting until it runs" >&2
for ((i = 0; i < 100; i++)); do
  state=$("$GTGEN" status "$RUNNING_JOB" --json | json_field state)
  [[ $state == RUNNING ]] && break
  sleep 0.1
done
[[ $state == RUNNING ]] || die "job $RUNNING_JOB: $state, not RUNNING"

echo "load-test: $CLIENTS clients for ${SECONDS_RUN}s against $GTGEN_COORDINATOR" >&2
rc=0
timeout $((SECONDS_RUN + 60)) "$DRIVER" --coordinator "$GTGEN_COORDINATOR" --query-job "$SMALL_JOB" \
  --watch-job "$RUNNING_JOB" --clients "$CLIENTS" --seconds "$SECONDS_RUN" || rc=$?
echo "load-test: running job after the load:" >&2
"$GTGEN" status "$RUNNING_JOB" --json | python3 -c \
  "import json,sys; j=json.load(sys.stdin); print('  state', j['state'], 'tasks', j['tasks_done'], '/', j['tasks_total'], 'workers', [(w['worker_id'], w['tasks_done']) for w in j['workers']])" >&2
exit $rc
