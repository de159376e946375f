#!/usr/bin/env bash
# `cmake --install BUILD --prefix DIR` installs working programs (issue 20):
# bin/gtgen, bin/gtgen-coordinator, bin/gtgen-worker answer --version, the
# installed `gtgen local --grid 6` makes a table, and the documentation
# (docs/cli.md, README.md, LICENSE) is under share/doc/gtgen.
# Usage: install_test.sh BUILD_DIR
set -u
build=$1
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
fail=0
bad() { fail=1; echo "FAIL: $*"; }
if ! cmake --install "$build" --prefix "$prefix" >"$prefix/install.log" 2>&1; then
  cat "$prefix/install.log"
  echo "FAIL: cmake --install"
  exit 1
fi
for p in gtgen gtgen-coordinator gtgen-worker; do
  [ -x "$prefix/bin/$p" ] || bad "bin/$p not installed"
  "$prefix/bin/$p" --version | grep -q "^$p " || bad "installed $p --version"
done
for d in cli.md README.md LICENSE; do
  [ -s "$prefix/share/doc/gtgen/$d" ] || bad "share/doc/gtgen/$d not installed"
done
# Away from the build and source trees: the aircraft data are compiled in.
cd "$prefix" || exit 1
if ! timeout 300 "$prefix/bin/gtgen" local --aircraft f4 --grid 6 --threads 2 --json \
    >"$prefix/local.json" 2>"$prefix/err"; then
  bad "installed gtgen local --grid 6: $(cat "$prefix/err")"
elif ! grep -q '"gains"' "$prefix/local.json"; then
  bad "installed gtgen local --grid 6 printed no gains"
fi
[ "$fail" -eq 0 ] && echo "install: ok"
exit $fail
