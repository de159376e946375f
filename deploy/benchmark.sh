#!/usr/bin/env bash
# Benchmark (not a test): the full default F-4 job (`gtgen submit --aircraft f4`,
# every option at its default) on a local cluster with one worker, then with
# two, each on a fresh database; prints the wall times and the speedup as
# Markdown rows for docs/benchmarks.md.
#
#   GTGEN_BUILD_DIR=build deploy/benchmark.sh [extra submit flags, e.g. --grid 20]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${GTGEN_BUILD_DIR:-build}
GTGEN=$BUILD/client/gtgen
[[ -x $GTGEN ]] || { echo "benchmark: no $GTGEN (build first)" >&2; exit 1; }
work=$(mktemp -d /tmp/gtgen-bench-XXXXXX)
trap 'for d in "$work"/w*; do GTGEN_CLUSTER_DIR=$d deploy/local-cluster.sh stop >/dev/null 2>&1 || true; done; rm -rf "$work"' EXIT

declare -A seconds
for workers in 1 2; do
  dir=$work/w$workers
  GTGEN_CLUSTER_DIR=$dir GTGEN_BUILD_DIR=$BUILD GTGEN_PORT=0 GTGEN_WORKERS=$workers \
    deploy/local-cluster.sh start >/dev/null
  export GTGEN_COORDINATOR=$(<"$dir/address")
  start=$(date +%s.%N)
  job=$("$GTGEN" submit --aircraft f4 "$@" 2>/dev/null)
  "$GTGEN" watch "$job" >/dev/null
  end=$(date +%s.%N)
  seconds[$workers]=$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')
  tasks=$("$GTGEN" status "$job" --json | sed -n 's/.*"tasks_total": \([0-9]*\).*/\1/p')
  solve=$("$GTGEN" status "$job" --json | sed -n 's/.*"solve_wall_s": \([0-9.]*\).*/\1/p')
  printf '| %d worker%s | %s tasks | %.1f s wall | %.1f s of solves |\n' "$workers" \
    "$([[ $workers == 1 ]] && echo '' || echo s)" "$tasks" "${seconds[$workers]}" "$solve"
  GTGEN_CLUSTER_DIR=$dir deploy/local-cluster.sh stop >/dev/null
done
printf '| speedup | | %.2fx | |\n' "$(awk -v a="${seconds[1]}" -v b="${seconds[2]}" 'BEGIN { print a / b }')"
