#!/usr/bin/env bash
# Installs the dependencies, builds, and runs every test label (unit,
# integration, cluster, faults) with ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
build_dir=${GTGEN_BUILD_DIR:-build}
ctest --test-dir "$build_dir" --output-on-failure -j2 --timeout 900
