#!/usr/bin/env bash
# The coordinator's capacity on loopback (issue 18; not part of ctest):
#
#   deploy/coordinator-capacity.sh N...      e.g. deploy/coordinator-capacity.sh 1 8 64 256
#
# For each N: a fresh gtgen-coordinator (new database in a temp dir) and
# gtgen-capacity-driver with N simulated workers (the real worker loop, a
# solver that sleeps GTGEN_CAPACITY_SOLVE_MS per neighbor task, default 2.7,
# and returns a valid result), measured for GTGEN_CAPACITY_SECONDS (default 5)
# after a warm-up. Prints one JSON line per N: simulated_workers, tasks_per_s,
# coordinator_cpu_us_per_task, lease_latency_p99_ms (and more fields; see
# tests/capacity/capacity_driver.cc). The first run solves one nominal and one
# neighbor task for real (a few seconds) and caches them for the others.
# Environment: GTGEN_BUILD_DIR (default build), GTGEN_CAPACITY_BATCH (16),
# GTGEN_CAPACITY_DIR (default a new temp dir, removed at the end),
# GTGEN_CAPACITY_COORDINATOR_FLAGS (more coordinator flags).
set -euo pipefail

(($# > 0)) || { echo "usage: $0 N... (simulated workers per run, e.g. 1 8 64 256)" >&2; exit 2; }
BUILD=${GTGEN_BUILD_DIR:-build}
BUILD=$(cd "$BUILD" && pwd)
COORDINATOR=$BUILD/server/gtgen-coordinator
DRIVER=$BUILD/tests/capacity/gtgen-capacity-driver
die() { echo "coordinator-capacity: $*" >&2; exit 1; }
[[ -x $COORDINATOR ]] || die "no $COORDINATOR (build first, or set GTGEN_BUILD_DIR)"
[[ -x $DRIVER ]] || die "no $DRIVER (cmake --build $BUILD --target gtgen-capacity-driver)"
for n in "$@"; do
  [[ $n =~ ^[0-9]+$ ]] && ((n >= 1 && n <= 1024)) || die "N=$n: must be a whole number in [1, 1024]"
done
DIR=${GTGEN_CAPACITY_DIR:-$(mktemp -d /tmp/gtgen_capacity_XXXXXX)}
mkdir -p "$DIR/cache"
read -r -a EXTRA <<<"${GTGEN_CAPACITY_COORDINATOR_FLAGS:-}"
PID=
cleanup() {
  if [[ -n $PID ]] && kill -0 "$PID" 2>/dev/null; then
    kill -TERM "$PID" 2>/dev/null || true
    wait "$PID" 2>/dev/null || true
  fi
  [[ -n ${GTGEN_CAPACITY_DIR:-} ]] || rm -rf "$DIR"
}
trap cleanup EXIT

for n in "$@"; do
  run=$DIR/run-$n
  rm -rf "$run"
  mkdir -p "$run"
  "$COORDINATOR" --db "$run/gtgen.db" --listen 127.0.0.1:0 --port-file "$run/port" \
    --log-level warn ${EXTRA[@]+"${EXTRA[@]}"} >"$run/coordinator.log" 2>&1 &
  PID=$!
  for ((i = 0; i < 200; i++)); do
    [[ -s $run/port ]] && break
    kill -0 "$PID" 2>/dev/null || { cat "$run/coordinator.log" >&2; die "coordinator exited"; }
    sleep 0.05
  done
  [[ -s $run/port ]] || die "coordinator did not start; log $run/coordinator.log"
  "$DRIVER" --coordinator "127.0.0.1:$(tr -d '[:space:]' <"$run/port")" --coordinator-pid "$PID" \
    --workers "$n" --solve-ms "${GTGEN_CAPACITY_SOLVE_MS:-2.7}" --batch "${GTGEN_CAPACITY_BATCH:-16}" \
    --seconds "${GTGEN_CAPACITY_SECONDS:-5}" --cache-dir "$DIR/cache" ||
    die "N=$n: the driver failed; coordinator log $run/coordinator.log"
  kill -TERM "$PID" 2>/dev/null || true
  wait "$PID" 2>/dev/null || true
  PID=
  rm -rf "$run"
done
