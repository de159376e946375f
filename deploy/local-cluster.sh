#!/usr/bin/env bash
# A local gtgen cluster on loopback: one coordinator and two workers.
#
#   deploy/local-cluster.sh start|stop|status
#
# Logs, pid files, the SQLite database and the coordinator's address live in
# one folder. Environment (all optional):
#   GTGEN_CLUSTER_DIR     the folder                     (default ./.gtgen-cluster)
#   GTGEN_BUILD_DIR       where the binaries were built  (default build)
#   GTGEN_PORT            coordinator port, 0 = any free (default 50051)
#   GTGEN_HOST            coordinator host               (default 127.0.0.1)
#   GTGEN_WORKERS         number of workers              (default 2)
#   GTGEN_WORKER_THREADS  threads per worker             (default 1)
#   GTGEN_NOMINAL_THREADS threads of a nominal task      (default: the machine's cores)
#   GTGEN_WORKER_FLAGS    more gtgen-worker flags, e.g. --separate-lease (default none)
#   GTGEN_DB              SQLite file                    (default $GTGEN_CLUSTER_DIR/gtgen.db)
# After `start`, $GTGEN_CLUSTER_DIR/address holds HOST:PORT; point the client
# at it with: export GTGEN_COORDINATOR=$(cat "$GTGEN_CLUSTER_DIR/address")
set -euo pipefail

DIR=${GTGEN_CLUSTER_DIR:-./.gtgen-cluster}
BUILD=${GTGEN_BUILD_DIR:-build}
PORT=${GTGEN_PORT:-50051}
HOST=${GTGEN_HOST:-127.0.0.1}
WORKERS=${GTGEN_WORKERS:-2}
THREADS=${GTGEN_WORKER_THREADS:-1}
NOMINAL_THREADS=${GTGEN_NOMINAL_THREADS:-}
read -r -a WORKER_FLAGS <<<"${GTGEN_WORKER_FLAGS:-}"
DB=${GTGEN_DB:-$DIR/gtgen.db}
COORDINATOR_BIN=$BUILD/server/gtgen-coordinator
WORKER_BIN=$BUILD/worker/gtgen-worker
START_TIMEOUT_S=20

die() { echo "local-cluster: $*" >&2; exit 1; }

# True if the pid in file $1 is running (just started: may not have exec'd yet).
running() {
  local pidfile=$1 pid
  [[ -f $pidfile ]] || return 1
  pid=$(<"$pidfile")
  [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null
}

# True if the pid in file $1 is a live gtgen process (not a reused pid).
alive() {
  local pidfile=$1 pid
  [[ -f $pidfile ]] || return 1
  pid=$(<"$pidfile")
  [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null || return 1
  tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -q gtgen-
}

stop_one() {
  local pidfile=$1 name pid i
  name=$(basename "$pidfile" .pid)
  if alive "$pidfile"; then
    pid=$(<"$pidfile")
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < 50; i++)); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then
      kill -KILL "$pid" 2>/dev/null || true
      echo "$name: killed (pid $pid)"
    else
      echo "$name: stopped (pid $pid)"
    fi
  fi
  rm -f "$pidfile"
}

cmd_stop() {
  [[ -d $DIR ]] || { echo "local-cluster: nothing in $DIR"; return 0; }
  local f
  for f in "$DIR"/worker-*.pid; do [[ -e $f ]] && stop_one "$f"; done
  [[ -e $DIR/coordinator.pid ]] && stop_one "$DIR/coordinator.pid"
  rm -f "$DIR/address" "$DIR/port"
  return 0
}

cmd_status() {
  local rc=0 f
  if [[ ! -e $DIR/coordinator.pid ]]; then
    echo "coordinator: not started ($DIR)"
    return 3
  fi
  if alive "$DIR/coordinator.pid"; then
    echo "coordinator: running (pid $(<"$DIR/coordinator.pid"), $(cat "$DIR/address" 2>/dev/null || echo '?'), log $DIR/coordinator.log)"
  else
    echo "coordinator: stopped"; rc=3
  fi
  for f in "$DIR"/worker-*.pid; do
    [[ -e $f ]] || continue
    if alive "$f"; then
      echo "$(basename "$f" .pid): running (pid $(<"$f"), log ${f%.pid}.log)"
    else
      echo "$(basename "$f" .pid): stopped"; rc=3
    fi
  done
  return $rc
}

cmd_start() {
  [[ -x $COORDINATOR_BIN ]] || die "no $COORDINATOR_BIN (build first, or set GTGEN_BUILD_DIR)"
  [[ -x $WORKER_BIN ]] || die "no $WORKER_BIN (build first, or set GTGEN_BUILD_DIR)"
  mkdir -p "$DIR"
  if alive "$DIR/coordinator.pid"; then
    echo "local-cluster: already running:"
    cmd_status
    return 0
  fi
  cmd_stop >/dev/null
  rm -f "$DIR/port" "$DIR/address"

  nohup "$COORDINATOR_BIN" --db "$DB" --listen "$HOST:$PORT" --port-file "$DIR/port" \
    >"$DIR/coordinator.log" 2>&1 </dev/null &
  echo $! >"$DIR/coordinator.pid"
  local i
  for ((i = 0; i < START_TIMEOUT_S * 10; i++)); do
    [[ -s $DIR/port ]] && break
    running "$DIR/coordinator.pid" || { tail -5 "$DIR/coordinator.log" >&2; die "coordinator exited; log: $DIR/coordinator.log"; }
    sleep 0.1
  done
  [[ -s $DIR/port ]] || die "coordinator did not start within ${START_TIMEOUT_S}s; log: $DIR/coordinator.log"
  local address="$HOST:$(tr -d '[:space:]' <"$DIR/port")"
  echo "$address" >"$DIR/address"

  for ((i = 1; i <= WORKERS; i++)); do
    nohup "$WORKER_BIN" --coordinator "$address" --threads "$THREADS" \
      ${NOMINAL_THREADS:+--nominal-threads "$NOMINAL_THREADS"} ${WORKER_FLAGS[@]+"${WORKER_FLAGS[@]}"} \
      >"$DIR/worker-$i.log" 2>&1 </dev/null &
    echo $! >"$DIR/worker-$i.pid"
  done
  local w ok
  for ((w = 1; w <= WORKERS; w++)); do
    ok=0
    for ((i = 0; i < START_TIMEOUT_S * 10; i++)); do
      if grep -q "registered as" "$DIR/worker-$w.log" 2>/dev/null; then ok=1; break; fi
      running "$DIR/worker-$w.pid" || break
      sleep 0.1
    done
    ((ok)) || { tail -5 "$DIR/worker-$w.log" >&2; die "worker-$w did not register; log: $DIR/worker-$w.log"; }
  done
  echo "local-cluster: coordinator on $address (db $DB), $WORKERS workers; logs in $DIR"
  echo "local-cluster: export GTGEN_COORDINATOR=$address"
}

case ${1:-} in
  start) cmd_start ;;
  stop) cmd_stop ;;
  status) cmd_status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
