#!/usr/bin/env bash
# Benchmark (not a test): the full default F-4 job (`gtgen submit --aircraft f4`,
# every option at its default) on a local cluster with one worker, then with
# two, each on a fresh database; prints the wall times, the job's two phases
# (the nominal; the neighbor solves with the reduction, from the job status)
# and the speedups as Markdown rows for docs/benchmarks.md, and the peak memory (VmHWM, the peak
# resident set size, from /proc/PID/status read after the job is DONE and just
# before the processes are stopped) of the coordinator and of each worker, and
# the coordinator's and the workers' CPU time during the timed job (/proc/PID/stat;
# on a loaded machine the workers' CPU is the steadier measure of the job's cost).
#
#   GTGEN_BUILD_DIR=build deploy/benchmark.sh [extra submit flags, e.g. --grid 20]
#
# Environment (optional):
#   GTGEN_BENCH_WORKERS  worker counts to run, in order (default "1 2"); repeat
#                        them ("1 2 1 2 1 2") for medians: the speedup rows use them
#   GTGEN_BENCH_LOCAL    1: also run `gtgen local` with the same flags in process
#                        (--threads 2) and print its wall time and peak memory
#   GTGEN_BENCH_STORED_NOMINAL  1: before the timed job, run a small job of the
#                        same aircraft and nominal problem (--grid 4, untimed) on
#                        the same cluster, so that the timed job reuses its
#                        stored nominal path (the rows say "nominal stored")
#   GTGEN_BENCH_JOBS     N > 1: submit the job N times at once and time until
#                        every one is DONE (the later ones wait for the first's
#                        nominal and reuse it unless the flags say
#                        --no-reuse-nominal); the row reports the first and the
#                        last DONE, the other figures are the first job's
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${GTGEN_BUILD_DIR:-build}
GTGEN=$BUILD/client/gtgen
[[ -x $GTGEN ]] || { echo "benchmark: no $GTGEN (build first)" >&2; exit 1; }
WORKER_COUNTS=${GTGEN_BENCH_WORKERS:-1 2}
work=$(mktemp -d /tmp/gtgen-bench-XXXXXX)
trap 'for d in "$work"/run*; do GTGEN_CLUSTER_DIR=$d deploy/local-cluster.sh stop >/dev/null 2>&1 || true; done; rm -rf "$work"' EXIT

# Peak resident set size [MiB] of the live process whose pid is in file $1.
peak_mib() {
  local pid kib
  pid=$(<"$1")
  kib=$(sed -n 's/^VmHWM:[[:space:]]*\([0-9]*\) kB/\1/p' "/proc/$pid/status" 2>/dev/null || true)
  [[ -n $kib ]] || { echo "?"; return; }
  awk -v k="$kib" 'BEGIN { printf "%.1f", k / 1024 }'
}

# CPU time [ms] (user + system) the live process whose pid is in file $1 has
# used so far, from /proc/PID/stat (fields 14 and 15, after the command name).
cpu_ms() {
  local pid
  pid=$(<"$1")
  sed 's/^.*) //' "/proc/$pid/stat" 2>/dev/null |
    awk -v hz="$(getconf CLK_TCK)" '{ printf "%d", ($12 + $13) * 1000 / hz }'
}

declare -A seconds neighbor_s
run=0
for workers in $WORKER_COUNTS; do
  # A fresh folder and database for every run (a stored nominal only if asked).
  run=$((run + 1))
  dir=$work/run$run-w$workers
  GTGEN_CLUSTER_DIR=$dir GTGEN_BUILD_DIR=$BUILD GTGEN_PORT=0 GTGEN_WORKERS=$workers \
    deploy/local-cluster.sh start >/dev/null
  export GTGEN_COORDINATOR=$(<"$dir/address")
  label=""
  if [[ ${GTGEN_BENCH_STORED_NOMINAL:-0} == 1 ]]; then
    warm=$("$GTGEN" submit --aircraft f4 "$@" --grid 4 2>/dev/null)
    "$GTGEN" watch "$warm" >/dev/null
    label=", nominal stored"
  fi
  cpu0=$(cpu_ms "$dir/coordinator.pid")
  declare -A wcpu0=()
  for ((i = 1; i <= workers; i++)); do wcpu0[$i]=$(cpu_ms "$dir/worker-$i.pid"); done
  start=$(date +%s.%N)
  job=$("$GTGEN" submit --aircraft f4 "$@" 2>/dev/null)
  others=()
  for ((k = 1; k < ${GTGEN_BENCH_JOBS:-1}; k++)); do
    others+=("$("$GTGEN" submit --aircraft f4 "$@" 2>/dev/null)")
  done
  "$GTGEN" watch "$job" >/dev/null
  end=$(date +%s.%N)
  for other in "${others[@]}"; do "$GTGEN" watch "$other" >/dev/null; done
  all_end=$(date +%s.%N)
  cpu1=$(cpu_ms "$dir/coordinator.pid")
  worker_cpu=""
  for ((i = 1; i <= workers; i++)); do
    worker_cpu+="${worker_cpu:+, }worker-$i $(($(cpu_ms "$dir/worker-$i.pid") - wcpu0[$i])) ms"
  done
  if ((${#others[@]} > 0)); then
    printf '| %d workers, %d jobs at once%s | first DONE after %.2f s | all DONE after %.2f s |\n' \
      "$workers" "$((${#others[@]} + 1))" "$label" \
      "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" \
      "$(awk -v a="$start" -v b="$all_end" 'BEGIN { print b - a }')"
  fi
  wall=$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')
  seconds[$workers]+="$wall "
  status=$("$GTGEN" status "$job" --json)
  field() { sed -n "s/.*\"$1\": \([0-9.e+-]*\).*/\1/p" <<<"$status"; }
  tasks=$(field tasks_total)
  solve=$(field solve_wall_s)
  # The job's phases from its status: the nominal (first lease to the nominal's
  # completion), then the neighbor solves and the reduction (to DONE).
  started=$(field started_unix_ms)
  nominal_done=$(field nominals_done_unix_ms)
  finished=$(field finished_unix_ms)
  nominal_s=$(awk -v a="$started" -v b="$nominal_done" 'BEGIN { print (b - a) / 1000 }')
  neighbors=$(awk -v a="$nominal_done" -v b="$finished" 'BEGIN { print (b - a) / 1000 }')
  neighbor_s[$workers]+="$neighbors "
  printf '| %d worker%s%s | %s tasks | %.2f s wall | %.1f s of solves | nominal %.2f s, neighbors and reduction %.2f s |\n' \
    "$workers" "$([[ $workers == 1 ]] && echo '' || echo s)" "$label" "$tasks" \
    "$wall" "$solve" "$nominal_s" "$neighbors"
  memory="coordinator $(peak_mib "$dir/coordinator.pid") MiB"
  for ((i = 1; i <= workers; i++)); do
    memory+=", worker-$i $(peak_mib "$dir/worker-$i.pid") MiB"
  done
  printf '| %d worker%s | peak RSS (VmHWM) | %s | CPU during the job: coordinator %d ms, %s |\n' \
    "$workers" "$([[ $workers == 1 ]] && echo '' || echo s)" "$memory" "$((cpu1 - cpu0))" \
    "$worker_cpu"
  GTGEN_CLUSTER_DIR=$dir deploy/local-cluster.sh stop >/dev/null
done
# Median of the numbers in $1 (the runs of one worker count).
median() { tr ' ' '\n' <<<"$1" | sed '/^$/d' | sort -g | awk '{ v[NR] = $1 } END {
  print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
if [[ -n ${seconds[1]:-} && -n ${seconds[2]:-} ]]; then
  # With repeated counts (GTGEN_BENCH_WORKERS="1 2 1 2 1 2"): the medians.
  w1=$(median "${seconds[1]}") w2=$(median "${seconds[2]}")
  n1=$(median "${neighbor_s[1]}") n2=$(median "${neighbor_s[2]}")
  printf '| speedup (medians: %s s / %s s) | | %.2fx | | neighbors and reduction %.2fx (%s s / %s s) |\n' \
    "$w1" "$w2" "$(awk -v a="$w1" -v b="$w2" 'BEGIN { print a / b }')" \
    "$(awk -v a="$n1" -v b="$n2" 'BEGIN { print a / b }')" "$n1" "$n2"
fi

if [[ ${GTGEN_BENCH_LOCAL:-0} == 1 ]]; then
  # In process. With GNU time: its maximum resident set size (getrusage
  # ru_maxrss, the same figure as VmHWM, taken at exit). Without it: VmHWM of
  # `gtgen local` polled every 0.1 s until it exits (the last value read is the
  # peak up to at most 0.1 s before the exit, after the solves).
  start=$(date +%s.%N)
  if /usr/bin/time -v true >/dev/null 2>&1; then
    /usr/bin/time -v -o "$work/local.time" "$GTGEN" local --aircraft f4 --threads 2 "$@" --json \
      >"$work/local.json"
    kib=$(sed -n 's/^[[:space:]]*Maximum resident set size (kbytes): \([0-9]*\)/\1/p' "$work/local.time")
    how="GNU time, ru_maxrss"
  else
    "$GTGEN" local --aircraft f4 --threads 2 "$@" --json >"$work/local.json" &
    pid=$!
    kib=""
    while kill -0 "$pid" 2>/dev/null; do
      k=$(sed -n 's/^VmHWM:[[:space:]]*\([0-9]*\) kB/\1/p' "/proc/$pid/status" 2>/dev/null || true)
      [[ -n $k ]] && kib=$k
      sleep 0.1
    done
    wait "$pid"
    how="VmHWM polled"
  fi
  end=$(date +%s.%N)
  printf '| gtgen local, 2 threads | %.1f s wall | peak RSS (%s) %s MiB |\n' \
    "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" "$how" \
    "$(awk -v k="${kib:-0}" 'BEGIN { printf "%.1f", k / 1024 }')"
fi
