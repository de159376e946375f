#!/usr/bin/env bash
# Offline checks of the Kubernetes manifests (no cluster needed): YAML syntax,
# each object against its kind's schema (npm package kubernetes-models) and
# gtgen's own rules (check.js); then the same check on deliberately broken
# copies must fail, so that a passing check means something.
#
#   deploy/kubernetes/check.sh
#
# Needs node and npm; the npm packages go to GTGEN_K8S_TOOLS (default
# deploy/kubernetes/.tools, installed once from the npm registry).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
TOOLS=${GTGEN_K8S_TOOLS:-$HERE/.tools}
command -v node >/dev/null || { echo "check.sh: no node (apt-get install nodejs npm)" >&2; exit 1; }
if [[ ! -d $TOOLS/node_modules/kubernetes-models || ! -d $TOOLS/node_modules/yaml ]]; then
  mkdir -p "$TOOLS"
  npm install --prefix "$TOOLS" --no-audit --no-fund --silent kubernetes-models@4 yaml@2 >&2
fi
export NODE_PATH=$TOOLS/node_modules
MANIFESTS=("$HERE/secret.yaml" "$HERE/coordinator.yaml" "$HERE/workers.yaml")
node "$HERE/check.js" "${MANIFESTS[@]}"

# Broken copies: each must be refused.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
broken=0
expect_refused() {
  local what=$1 file=$2 sedexpr=$3
  cp "${MANIFESTS[@]}" "$tmp/"
  sed -i -e "$sedexpr" "$tmp/$file"
  if cmp -s "$tmp/$file" "$HERE/$file"; then echo "check.sh: mutation '$what' changed nothing" >&2; exit 1; fi
  if node "$HERE/check.js" "$tmp/secret.yaml" "$tmp/coordinator.yaml" "$tmp/workers.yaml" >/dev/null 2>&1; then
    echo "check.sh: broken copy not refused: $what" >&2
    broken=1
  fi
}
expect_refused "YAML syntax" coordinator.yaml 's/^  replicas: 1 .*/  replicas: [1/'
expect_refused "schema: replicas a string" workers.yaml 's/^  replicas: 4/  replicas: four/'
expect_refused "schema: probe port not a number" coordinator.yaml '0,/^              port: 50051$/s//              port: fifty/'
expect_refused "schema: bad podManagementPolicy" coordinator.yaml 's/OrderedReady/Sometimes/'
expect_refused "two coordinators" coordinator.yaml 's/^  replicas: 1 .*/  replicas: 2/'
expect_refused "worker grace shorter than its stop" workers.yaml 's/terminationGracePeriodSeconds: 30/terminationGracePeriodSeconds: 10/'
expect_refused "no drain" coordinator.yaml '/--drain-ms=/d'
expect_refused "worker dials another service" workers.yaml 's/--coordinator=gtgen-coordinator:50051/--coordinator=elsewhere:50051/'
((broken == 0)) || exit 1
echo "check.sh: 8 broken copies refused"
