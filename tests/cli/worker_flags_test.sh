#!/usr/bin/env bash
# Bad flags to gtgen-worker: each must exit with status 2 before connecting to
# anything, the first line on stderr naming the flag and the problem.
# Usage: worker_flags_test.sh GTGEN_WORKER_BINARY
set -u
worker=$1
pass=0
fail=0

check() {  # expected text on the first line, flags...
  local expect=$1
  shift
  local err rc first
  err=$(timeout 20 "$worker" --coordinator 127.0.0.1:1 "$@" 2>&1 >/dev/null)
  rc=$?
  first=$(printf '%s\n' "$err" | head -n 1)
  if [ $rc -eq 2 ] && printf '%s' "$first" | grep -qF -- "$expect"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: $* (rc=$rc): $first"
  fi
}

check "--batch: '0': expected an integer in [1, 64]" --batch 0
check "--batch: '65': expected an integer in [1, 64]" --batch 65
check "--batch: '4x': expected an integer in [1, 64]" --batch=4x
check "--batch: 1 required N missing" --batch
check "--threads: '0': expected an integer in [1, 256]" --threads 0
check "--nominal-threads: '65': expected an integer in [1, 64]" --nominal-threads 65
check "--stop-grace-s: '3601': expected an integer in [0, 3600]" --stop-grace-s 3601
check "--idle-exit-s: 'x': expected an integer in [0, 86400]" --idle-exit-s x
check "separate-lease was given a disallowed flag override" --separate-lease=yes
check "unknown flag --batches" --batches 4
check "unexpected argument 'extra'" extra

echo "worker flags: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
