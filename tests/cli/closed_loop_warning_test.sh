#!/usr/bin/env bash
# A large closed-loop range deficit is warned about (issue 20): a coarse
# fixed-grid F-4 table (--grid 8, about 4.35 % short of the optimal range from
# zero offset) flown by `gtgen simulate` (JSON and text) and by `gtgen report`
# gets the warning on stderr, naming the deficit and what to do (a finer
# grid), and the JSON fields say so. (The default table's closed loop does
# not warn: default_grid_test.sh.)
# Usage: closed_loop_warning_test.sh GTGEN_BINARY
set -u
gtgen=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
source "$(dirname "$0")/json_check.sh"
die() { echo "FAIL: $*"; exit 1; }
warning="warning: the closed loop from +0 ft"

timeout 300 "$gtgen" local --aircraft f4 --grid 8 --threads 2 --out "$tmp/t8.json" >/dev/null \
  2>"$tmp/err_local" || die "gtgen local --grid 8: $(cat "$tmp/err_local")"

timeout 300 "$gtgen" simulate --table "$tmp/t8.json" --json >"$tmp/out.json" 2>"$tmp/err" ||
  die "gtgen simulate --json: $(cat "$tmp/err")"
check "simulate --json: range_deficit_large" '.range_deficit_large == true'
check "simulate --json: the threshold is 0.5 %" '.range_deficit_threshold_fraction == 0.005'
check "simulate --json: deficit 4.35 % (4 % .. 5 %)" \
  '.range_deficit_fraction > 0.04 and .range_deficit_fraction < 0.05'
grep -q "^gtgen: $warning" "$tmp/err" || { echo "FAIL: simulate --json: no warning: $(cat "$tmp/err")"; fail=1; }
grep -qE "short of the optimal range by 4\.[0-9]+ %" "$tmp/err" ||
  { echo "FAIL: simulate: the warning does not give the deficit: $(cat "$tmp/err")"; fail=1; }
grep -q "more than its 8 fixed --grid points" "$tmp/err" ||
  { echo "FAIL: simulate: the warning does not say to make the grid finer: $(cat "$tmp/err")"; fail=1; }
[ "$(grep -c . "$tmp/err")" -eq 1 ] || { echo "FAIL: simulate: not one line on stderr: $(cat "$tmp/err")"; fail=1; }

timeout 300 "$gtgen" simulate --table "$tmp/t8.json" >"$tmp/out.txt" 2>"$tmp/err" ||
  die "gtgen simulate: $(cat "$tmp/err")"
grep -q "^gtgen: $warning" "$tmp/err" || { echo "FAIL: simulate (text): no warning: $(cat "$tmp/err")"; fail=1; }
grep -q "deficit" "$tmp/out.txt" || { echo "FAIL: simulate (text): no result on stdout"; fail=1; }

timeout 300 "$gtgen" report --table "$tmp/t8.json" --altitude-offsets 0 --out "$tmp/report" --json \
  >"$tmp/out.json" 2>"$tmp/err" || die "gtgen report: $(cat "$tmp/err")"
check "report --json: one large deficit, from 0 ft" \
  '.large_range_deficits | length == 1 and .[0].altitude_offset_ft == 0'
check "report --json: its fraction" '.large_range_deficits[0].range_deficit_fraction > 0.04'
check "report --json: the threshold" '.range_deficit_threshold_fraction == 0.005'
grep -q "^gtgen report: $warning" "$tmp/err" || { echo "FAIL: report: no warning: $(cat "$tmp/err")"; fail=1; }
grep -q "$warning" "$tmp/report/index.html" || { echo "FAIL: report: no warning on the page"; fail=1; }
exit $fail
