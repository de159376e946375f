#!/usr/bin/env bash
# Installs the Debian packages gtgen builds and runs with (root or sudo).
# Runs `apt-get update` once, then installs without recommends.
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  libeigen3-dev libsundials-dev libabsl-dev nlohmann-json3-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libsqlite3-dev sqlite3
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libspdlog-dev
  libssl-dev openssl jq
  man-db  # the man-page test renders the generated pages with man -l (groff)
  chromium  # the report test renders gtgen report's page headless (issue 17)
  # The `slurm` test (tests/slurm): a real single-node Slurm; bc for its timings.
  slurm-wlm munge bc
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all packages present"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y --no-install-recommends "${missing[@]}"
