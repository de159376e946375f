#!/usr/bin/env bash
# ctest `slurm` (issue 18): the scripts of deploy/slurm/ on a real single-node
# Slurm brought up on this machine (tests/slurm/single_node_slurm.sh; needs
# root and the slurm-wlm and munge packages of scripts/install-deps.sh).
#
#   tests/slurm/slurm_test.sh BUILD_DIR SOURCE_DIR
#
# 1. gtgen-job.sbatch with two worker tasks makes an F-4 table (--grid 8):
#    the Slurm job COMPLETES with exit 0, both workers solved tasks, and the
#    exported table equals `gtgen local` with the same options.
#    The same script on a --grid GTGEN_SLURM_TEST_GRID job, scancelled once a
#    third of its tasks are done, leaves no task leased and its coordinator
#    drained; submitted again with no options it resumes that job and
#    finishes it (every task attempts 1, table equal to `gtgen local`).
# 2. gtgen-coordinator.sbatch serves a database; an F-4 job (--grid
#    GTGEN_SLURM_TEST_GRID, default 300) is worked on by an array of two
#    gtgen-workers.sbatch elements, scancelled once a third of its tasks are
#    done; then no task is leased within 3 s (given back or finished, not left
#    to expire: --lease-ms is 120 s), the job is still RUNNING and not done.
#    A second array finishes it: the table equals `gtgen local`, every task is
#    DONE with one solution and attempts 1 (no lease expired, none counted
#    twice), and the workers' logs of both arrays show each task solved once.
#    The second array's workers stop by themselves when idle (--idle-exit-s).
# Everything lives in one temp dir (kept if GTGEN_SLURM_TEST_KEEP=1); the
# daemons are stopped by their saved pids whatever happens.
set -euo pipefail

BUILD=$(cd "${1:?usage: slurm_test.sh BUILD_DIR SOURCE_DIR}" && pwd)
SRC=$(cd "${2:?usage: slurm_test.sh BUILD_DIR SOURCE_DIR}" && pwd)
GRID2=${GTGEN_SLURM_TEST_GRID:-300}
REL_TOL=1e-9           # tables: every number (wall-clock fields aside) to this relative difference
JOB_TIMEOUT_S=120      # each Slurm job and gtgen job
RELEASE_WINDOW_S=3     # leases gone after the array's end (lease expiry would take 120 s)
START=$(date +%s.%N)

T=$(mktemp -d /tmp/gtgen_slurm_test_XXXXXX)
chmod 755 "$T"
SLURM_DIR=$T/slurm
say() { printf 'slurm_test: %6.1fs %s\n' "$(echo "$(date +%s.%N) - $START" | bc)" "$*"; }
fail() { echo "slurm_test: FAIL: $*" >&2; exit 1; }

cleanup() {
  local rc=$?
  if [[ -f $SLURM_DIR/slurm.conf ]]; then
    export SLURM_CONF=$SLURM_DIR/slurm.conf
    local jobs
    jobs=$(squeue -h -o %A 2>/dev/null | sort -u || true)
    if [[ -n $jobs ]]; then
      # shellcheck disable=SC2086
      scancel $jobs 2>/dev/null || true
      for ((i = 0; i < 100; i++)); do
        [[ -z $(squeue -h 2>/dev/null) ]] && break
        sleep 0.1
      done
    fi
  fi
  bash "$SRC/tests/slurm/single_node_slurm.sh" stop "$SLURM_DIR" || true
  # Any gtgen process of this test still alive (it would be a bug): by pid.
  local p
  for p in $(pgrep -f "$T/" 2>/dev/null || true); do
    [[ $p == "$$" ]] && continue
    tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | grep -q "gtgen-" || continue
    echo "slurm_test: killing stray $(tr '\0' ' ' <"/proc/$p/cmdline")" >&2
    kill -KILL "$p" 2>/dev/null || true
  done
  if ((rc != 0)) || [[ ${GTGEN_SLURM_TEST_KEEP:-0} == 1 ]]; then
    if ((rc != 0)); then
      for f in "$T"/one/logs/*.log "$T"/one/batch.out "$T"/two/*.out "$T"/two/*.log; do
        [[ -f $f ]] && { echo "--- $f (last 15 lines)"; tail -15 "$f"; } >&2
      done
    fi
    if [[ ${GTGEN_SLURM_TEST_KEEP:-0} == 1 ]]; then echo "slurm_test: kept $T" >&2; else rm -rf "$T"; fi
  else
    rm -rf "$T"
  fi
  exit $rc
}
trap cleanup EXIT

for b in sqlite3 jq bc; do command -v $b >/dev/null || fail "no $b (scripts/install-deps.sh)"; done
# The programs in one folder, as `cmake --install` lays them out.
mkdir -p "$T/bin"
ln -s "$BUILD/client/gtgen" "$BUILD/server/gtgen-coordinator" "$BUILD/worker/gtgen-worker" "$T/bin/"
GTGEN=$T/bin/gtgen
export GTGEN_BIN=$T/bin

# The reference tables, made while Slurm comes up and the first jobs run.
"$GTGEN" local --aircraft f4 --grid 8 --threads 1 --out "$T/local8.json" >/dev/null 2>"$T/local8.err" &
LOCAL8=$!
"$GTGEN" local --aircraft f4 --grid "$GRID2" --threads 1 --out "$T/local2.json" >/dev/null 2>"$T/local2.err" &
LOCAL2=$!

bash "$SRC/tests/slurm/single_node_slurm.sh" start "$SLURM_DIR" >"$T/slurm-start.log" 2>&1 ||
  { cat "$T/slurm-start.log" >&2; fail "single-node Slurm did not come up"; }
export SLURM_CONF=$SLURM_DIR/slurm.conf
say "Slurm up ($(sinfo -h -o '%N %T %c CPUs'))"

# Slurm job state (COMPLETED, CANCELLED, ...) of job $1, or of every element
# of array $1 (one line each).
job_states() { scontrol show job -o "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
# Waits until no job of $1 is PENDING, RUNNING, COMPLETING or CONFIGURING.
wait_slurm_job() {
  local id=$1 i states
  for ((i = 0; i < JOB_TIMEOUT_S * 5; i++)); do
    states=$(job_states "$id")
    if [[ -n $states ]] && ! grep -qE 'PENDING|RUNNING|COMPLETING|CONFIGURING|SUSPENDED' <<<"$states"; then
      return 0
    fi
    sleep 0.2
  done
  fail "Slurm job $id not finished after ${JOB_TIMEOUT_S}s: $(job_states "$id" | tr '\n' ' ')"
}
status_field() { "$GTGEN" status "$1" --json | jq -r ".$2"; }

# Compares two table documents: the same keys, strings and booleans, and
# every number to REL_TOL (relative to the larger magnitude, absolute below
# 1e-300), wall-clock fields (wall_s, *_wall_s), the worker count and the
# service's reuse_nominal option (not a `gtgen local` option) aside.
compare_tables() {
  jq -n --slurpfile a "$1" --slurpfile b "$2" --argjson tol "$REL_TOL" '
    def skip($p): any($p[]; type == "string" and (test("wall_s$") or . == "threads" or . == "reuse_nominal"));
    def leaves($d): [$d | paths(scalars) as $p | select(skip($p) | not) | [$p, ($d | getpath($p))]];
    (leaves($a[0])) as $la | (leaves($b[0])) as $lb |
    if ($la | map(.[0])) != ($lb | map(.[0])) then
      "different fields: \(($la | map(.[0])) - ($lb | map(.[0])) | .[0:3]) / \(($lb | map(.[0])) - ($la | map(.[0])) | .[0:3])"
    else
      [range(0; $la | length) as $i | $la[$i] as $x | $lb[$i] as $y |
        select(if ($x[1] | type) == "number" and ($y[1] | type) == "number" then
                 (($x[1] - $y[1]) | fabs) > $tol * ([($x[1] | fabs), ($y[1] | fabs), 1e-300] | max)
               else $x[1] != $y[1] end) | "\($x[0] | map(tostring) | join("/")): \($x[1]) vs \($y[1])"]
      | if length == 0 then "equal" else "\(length) differ, first: \(.[0:3] | join("; "))" end
    end' | tr -d '"'
}

# --- 1. The whole job in one allocation ------------------------------------
mkdir -p "$T/one"
JOB1=$(cd "$T/one" && GTGEN_DB=$T/one/f4.db GTGEN_OUT=$T/one/table.json GTGEN_LOG_DIR=$T/one/logs \
  sbatch --parsable --ntasks=2 --output="$T/one/batch.out" \
  "$SRC/deploy/slurm/gtgen-job.sbatch" --aircraft f4 --grid 8)
say "submitted gtgen-job.sbatch as Slurm job $JOB1 (2 worker tasks, --grid 8)"
wait_slurm_job "$JOB1"
state=$(job_states "$JOB1")
exit_code=$(scontrol show job -o "$JOB1" | grep -o 'ExitCode=[0-9:]*' | cut -d= -f2)
[[ $state == COMPLETED && $exit_code == 0:0 ]] ||
  fail "Slurm job $JOB1: $state, exit $exit_code (expected COMPLETED 0:0); see $T/one/batch.out"
[[ -s $T/one/table.json ]] || fail "job 1 wrote no table ($T/one/table.json)"
wait "$LOCAL8" || { cat "$T/local8.err" >&2; fail "gtgen local --grid 8 failed"; }
verdict=$(compare_tables "$T/one/table.json" "$T/local8.json")
[[ $verdict == equal ]] || fail "job 1's table vs gtgen local --grid 8: $verdict"
workers1=$(sqlite3 "$T/one/f4.db" "SELECT COUNT(DISTINCT worker_id) FROM solutions")
tasks1=$(sqlite3 "$T/one/f4.db" "SELECT COUNT(*) FROM tasks WHERE state = 'DONE'")
((workers1 == 2)) || fail "job 1: tasks solved by $workers1 workers, expected the 2 srun tasks"
ls "$T/one/logs"/worker-*.log >/dev/null 2>&1 || fail "job 1: no worker logs"
pgrep -f "$T/one/f4.db" >/dev/null && fail "job 1: its coordinator is still running after the job"
say "job 1 COMPLETED: $tasks1 tasks on 2 workers; table equals gtgen local --grid 8"

# --- 2. Coordinator service, worker arrays, scancel half-way ---------------
# --- 1b. The same script cancelled half-way and submitted again: it resumes --
# A second job in job 1's database (its nominal solved again: a reused one
# would mark the table as reused, unlike `gtgen local`'s).
q1() { sqlite3 "$T/one/f4.db" "$1"; }
JOB1B=$(cd "$T/one" && GTGEN_DB=$T/one/f4.db GTGEN_LOG_DIR=$T/one/logs-b GTGEN_OUT=$T/one/table-b.json \
  sbatch --parsable --ntasks=2 --output="$T/one/batch-b.out" \
  "$SRC/deploy/slurm/gtgen-job.sbatch" --aircraft f4 --grid "$GRID2" --no-reuse-nominal)
total_b=$((1 + 5 * GRID2))
done_b=0
for ((i = 0; i < JOB_TIMEOUT_S * 20; i++)); do
  done_b=$(q1 "SELECT COUNT(*) FROM tasks WHERE job_id = 2 AND state = 'DONE'" 2>/dev/null || echo 0)
  ((done_b * 3 >= total_b)) && break
  sleep 0.05
done
((done_b * 3 >= total_b)) || fail "gtgen-job.sbatch (Slurm job $JOB1B): $done_b of $total_b tasks done after ${JOB_TIMEOUT_S}s"
scancel "$JOB1B"
wait_slurm_job "$JOB1B"
[[ $(job_states "$JOB1B") == CANCELLED ]] || fail "Slurm job $JOB1B: $(job_states "$JOB1B"), expected CANCELLED"
leased_b=$(q1 "SELECT COUNT(*) FROM tasks WHERE state = 'LEASED'")
done_b=$(q1 "SELECT COUNT(*) FROM tasks WHERE job_id = 2 AND state = 'DONE'")
((leased_b == 0)) || fail "after scancel of gtgen-job.sbatch: $leased_b tasks still leased (not given back)"
((done_b < total_b)) || fail "job 2 of $T/one/f4.db finished before the scancel took effect (raise GTGEN_SLURM_TEST_GRID)"
grep -q "drained: no task leased" "$T/one/logs-b/coordinator.log" ||
  fail "gtgen-job.sbatch's coordinator did not drain on scancel"
say "gtgen-job.sbatch (--grid $GRID2) scancelled at $done_b/$total_b tasks: none leased, coordinator drained"
JOB1C=$(cd "$T/one" && GTGEN_DB=$T/one/f4.db GTGEN_LOG_DIR=$T/one/logs-c GTGEN_OUT=$T/one/table-b.json \
  sbatch --parsable --ntasks=2 --output="$T/one/batch-c.out" "$SRC/deploy/slurm/gtgen-job.sbatch")
wait_slurm_job "$JOB1C"
[[ $(job_states "$JOB1C") == COMPLETED ]] || fail "resubmitted gtgen-job.sbatch (Slurm job $JOB1C): $(job_states "$JOB1C")"
grep -q "resuming job 2" "$T/one/batch-c.out" || fail "the resubmitted script did not resume job 2: $(head -3 "$T/one/batch-c.out")"
n_b=$(q1 "SELECT COUNT(*) FROM tasks WHERE job_id = 2 AND state = 'DONE' AND attempts = 1")
s_b=$(q1 "SELECT COUNT(*) FROM solutions WHERE job_id = 2")
((n_b == total_b && s_b == total_b)) ||
  fail "resumed job 2: $n_b of $total_b tasks DONE with attempts 1, $s_b solutions"
wait "$LOCAL2" || { cat "$T/local2.err" >&2; fail "gtgen local --grid $GRID2 failed"; }
LOCAL2=
verdict=$(compare_tables "$T/one/table-b.json" "$T/local2.json")
[[ $verdict == equal ]] || fail "resumed job 2's table vs gtgen local --grid $GRID2: $verdict"
say "resubmitted gtgen-job.sbatch resumed job 2: $total_b tasks DONE, attempts 1 each; table equals gtgen local"

mkdir -p "$T/two"
export GTGEN_DB=$T/two/service.db GTGEN_PORT=0 GTGEN_COORDINATOR_FLAGS="--lease-ms 120000"
COORD=$(sbatch --parsable --output="$T/two/coordinator.out" "$SRC/deploy/slurm/gtgen-coordinator.sbatch")
unset GTGEN_DB GTGEN_PORT GTGEN_COORDINATOR_FLAGS
for ((i = 0; i < JOB_TIMEOUT_S * 10; i++)); do
  [[ -s $T/two/service.db.address ]] && break
  sleep 0.1
done
[[ -s $T/two/service.db.address ]] || fail "gtgen-coordinator.sbatch (Slurm job $COORD) wrote no address"
export GTGEN_COORDINATOR=$(<"$T/two/service.db.address") GTGEN_TOKEN_FILE=$T/two/service.db.token
export GTGEN_ADDRESS_FILE=$T/two/service.db.address
say "coordinator service up as Slurm job $COORD on $GTGEN_COORDINATOR"
JOB2=$("$GTGEN" submit --aircraft f4 --grid "$GRID2" --json | jq -r .job_id)
[[ -n $JOB2 && $JOB2 != null ]] || fail "gtgen submit gave no job id"

ARRAY1=$(GTGEN_IDLE_EXIT_S=0 sbatch --parsable --array=1-2 --output="$T/two/workers-a-%a.out" \
  "$SRC/deploy/slurm/gtgen-workers.sbatch")
say "job $JOB2 (--grid $GRID2) submitted; worker array $ARRAY1 (2 elements)"
done_at_cancel=0
total=0
for ((i = 0; i < JOB_TIMEOUT_S * 20; i++)); do
  read -r done_at_cancel total < <("$GTGEN" status "$JOB2" --json | jq -r '"\(.tasks_done) \(.tasks_total)"')
  ((total > 1 && done_at_cancel * 3 >= total)) && break
  sleep 0.05
done
((total > 1 && done_at_cancel * 3 >= total)) || fail "job $JOB2: $done_at_cancel of $total tasks done after ${JOB_TIMEOUT_S}s"
scancel "$ARRAY1"
say "scancel $ARRAY1 at $done_at_cancel of $total tasks done"
wait_slurm_job "$ARRAY1"
array_end=$(date +%s.%N)
states=$(job_states "$ARRAY1" | sort -u | tr '\n' ' ')
[[ $states == "CANCELLED " ]] || fail "array $ARRAY1 ended '$states', expected CANCELLED"
running=-1
for ((i = 0; i < RELEASE_WINDOW_S * 10; i++)); do
  running=$(status_field "$JOB2" tasks_running)
  ((running == 0)) && break
  sleep 0.1
done
((running == 0)) ||
  fail "job $JOB2: $running tasks still leased ${RELEASE_WINDOW_S}s after the array ended (not given back)"
given_back_after=$(echo "$(date +%s.%N) - $array_end" | bc)
state2=$(status_field "$JOB2" state)
done_after_cancel=$(status_field "$JOB2" tasks_done)
[[ $state2 == RUNNING ]] || fail "job $JOB2 is $state2 after the array's scancel, expected RUNNING"
((done_after_cancel < total)) || fail "job $JOB2 finished before the scancel took effect (raise GTGEN_SLURM_TEST_GRID)"
given_back=$(cat "$T"/two/workers-a-*.out | grep -c ': given back (' || true)
say "array cancelled: job $JOB2 RUNNING, $done_after_cancel/$total done, none leased (${given_back_after}s after; $given_back leases given back)"

ARRAY2=$(GTGEN_IDLE_EXIT_S=2 sbatch --parsable --array=1-2 --output="$T/two/workers-b-%a.out" \
  "$SRC/deploy/slurm/gtgen-workers.sbatch")
say "resubmitted the worker array as $ARRAY2"
state2=
for ((i = 0; i < JOB_TIMEOUT_S * 10; i++)); do
  state2=$(status_field "$JOB2" state)
  [[ $state2 == RUNNING || $state2 == QUEUED ]] || break
  sleep 0.1
done
[[ $state2 == DONE ]] || fail "job $JOB2 ended $state2, expected DONE"
"$GTGEN" export "$JOB2" --format json --out "$T/two/table.json"
say "job $JOB2 DONE"
wait_slurm_job "$ARRAY2"  # the workers stop by themselves (--idle-exit-s 2)
states=$(job_states "$ARRAY2" | sort -u | tr '\n' ' ')
[[ $states == "COMPLETED " ]] || fail "array $ARRAY2 ended '$states', expected COMPLETED (idle exit)"

verdict=$(compare_tables "$T/two/table.json" "$T/local2.json")
[[ $verdict == equal ]] || fail "job $JOB2's table vs gtgen local --grid $GRID2: $verdict"

# Nothing lost, nothing solved twice: the coordinator's records ...
q() { sqlite3 "$T/two/service.db" "$1"; }
n_tasks=$(q "SELECT COUNT(*) FROM tasks WHERE job_id = $JOB2")
n_done=$(q "SELECT COUNT(*) FROM tasks WHERE job_id = $JOB2 AND state = 'DONE'")
n_solutions=$(q "SELECT COUNT(*) FROM solutions WHERE job_id = $JOB2")
n_not_once=$(q "SELECT COUNT(*) FROM tasks WHERE job_id = $JOB2 AND attempts != 1")
((n_tasks == total && n_done == total && n_solutions == total)) ||
  fail "job $JOB2: $n_tasks tasks, $n_done DONE, $n_solutions solutions; expected $total each"
((n_not_once == 0)) || fail "job $JOB2: $n_not_once tasks with attempts != 1 (a lease expired or was counted twice)"
# ... and the workers' own logs: each task's solve reported once, by both arrays together.
grep -ho "job $JOB2 task [0-9]* ([a-z]*, attempt [0-9]*) done in" "$T"/two/workers-*.out |
  awk '{print $4}' | sort >"$T/two/solved"
n_solved=$(wc -l <"$T/two/solved")
n_unique=$(sort -u "$T/two/solved" | wc -l)
n_discarded=$(cat "$T"/two/workers-*.out | grep -c "job $JOB2 .*result discarded\|duplicate, ignored" || true)
((n_solved == total && n_unique == total && n_discarded == 0)) ||
  fail "workers' logs: $n_solved solves reported ($n_unique tasks), $n_discarded discarded or duplicate; expected each of the $total tasks once"
solved_a=$(grep -ho "job $JOB2 task [0-9]* ([a-z]*, attempt [0-9]*) done in" "$T"/two/workers-a-*.out | wc -l)
say "job $JOB2: $total tasks DONE, attempts 1 each, each solved once ($solved_a by array $ARRAY1, $((n_solved - solved_a)) by $ARRAY2); table equals gtgen local --grid $GRID2"

# The service stops cleanly on scancel: it drains (nothing leased) and exits.
scancel "$COORD"
wait_slurm_job "$COORD"
grep -q "drained: no task leased" "$T/two/coordinator.out" ||
  fail "the coordinator service did not drain on scancel: $(tail -3 "$T/two/coordinator.out")"
[[ ! -e $T/two/service.db.address ]] || fail "the coordinator service left its address file"
say "coordinator service drained and stopped on scancel; PASS"
