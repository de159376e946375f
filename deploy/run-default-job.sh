#!/usr/bin/env bash
# The main job end to end: installs the Debian packages, builds, starts a
# local cluster (a coordinator and two workers on loopback), submits the
# default F-4 job, watches it to the end, exports the table and prints where
# it is and a few gains. The cluster is stopped at the end unless
# GTGEN_KEEP_CLUSTER=1.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
export GTGEN_BUILD_DIR=${GTGEN_BUILD_DIR:-build}
export GTGEN_CLUSTER_DIR=${GTGEN_CLUSTER_DIR:-$PWD/.gtgen-cluster}
export GTGEN_PORT=${GTGEN_PORT:-0}
gtgen=$GTGEN_BUILD_DIR/client/gtgen

bash deploy/local-cluster.sh stop >/dev/null 2>&1 || true
bash deploy/local-cluster.sh start
if [ "${GTGEN_KEEP_CLUSTER:-0}" != 1 ]; then
  trap 'bash deploy/local-cluster.sh stop >/dev/null 2>&1 || true' EXIT
fi
export GTGEN_COORDINATOR=$(cat "$GTGEN_CLUSTER_DIR/address")

job=$("$gtgen" submit --aircraft f4 --json | sed -n 's/.*"job_id": *"\{0,1\}\([^",}]*\)"\{0,1\}.*/\1/p')
[ -n "$job" ] || { echo "run-default-job: submit returned no job id" >&2; exit 1; }
echo "submitted job $job (F-4, default options: error-controlled grid (at most 80 points), delta_h 0.05 ft, delta_gamma 1e-7 rad)"
"$gtgen" watch "$job"
"$gtgen" status "$job"
out_dir=$GTGEN_CLUSTER_DIR/tables
mkdir -p "$out_dir"
"$gtgen" export "$job" --format json --out "$out_dir/f4-$job.json"
"$gtgen" export "$job" --format csv --out "$out_dir/f4-$job.csv"
echo "gain table: $out_dir/f4-$job.json (and .csv)"
for e in 30000 5000 500 50; do
  "$gtgen" query "$job" --energy-to-go "$e"
done
