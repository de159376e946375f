#!/usr/bin/env bash
# Configures and builds gtgen into ${GTGEN_BUILD_DIR:-build} (Release, -Werror
# when CI is set; the service on unless GTGEN_BUILD_SERVICE=OFF, also in a
# build folder configured otherwise before).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${GTGEN_BUILD_DIR:-build}
werror=OFF
[ -n "${CI:-}" ] && werror=ON
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release -DGTGEN_WERROR=$werror \
  -DGTGEN_BUILD_SERVICE="${GTGEN_BUILD_SERVICE:-ON}"
cmake --build "$build_dir" -j"$(nproc)"
