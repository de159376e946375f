#!/usr/bin/env bash
# The default F-4 table (error-controlled grid, issue 15): it is made, meets
# its tolerance with at most 60 points, its knots' energies-to-go strictly
# decrease (a grid energy off its target once put two knots out of order and
# failed the default job), and `gtgen check-table` at 200 energies between the
# knots finds every spline within the tolerance; it gives no warning, and a
# coarse fixed grid (--grid 6) does (issue 20).
# Usage: default_grid_test.sh GTGEN_BINARY
set -u
gtgen=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
timeout 300 "$gtgen" local --aircraft f4 --threads 2 --out "$tmp/t.json" >/dev/null 2>"$tmp/err_local" ||
  fail "gtgen local (default grid) exited non-zero: $(cat "$tmp/err_local")"
points=$(jq '.energy_grid.points' "$tmp/t.json")
[ "$(jq '.energy_grid.rule' -r "$tmp/t.json")" = tolerance ] || fail "the default rule is not the tolerance grid"
[ "$(jq '.energy_grid.tolerance_met' "$tmp/t.json")" = true ] || fail "tolerance not met ($points points)"
[ "$points" -le 60 ] || fail "$points points (at most 60)"
jq -e '[.gains[].energy_to_go_ft] | . as $e | all(range(1; length); $e[.] < $e[. - 1])' \
  "$tmp/t.json" >/dev/null || fail "grid energies-to-go do not strictly decrease"
timeout 300 "$gtgen" check-table --table "$tmp/t.json" --points 200 --json >"$tmp/check.json" 2>"$tmp/err" ||
  fail "check-table exited non-zero: $(cat "$tmp/err")"
jq -e '.within_tolerance == true' "$tmp/check.json" >/dev/null ||
  fail "check-table: not within tolerance: $(head -c 400 "$tmp/check.json")"
[ -s "$tmp/err_local" ] && fail "the default table warned: $(cat "$tmp/err_local")"
timeout 300 "$gtgen" local --aircraft f4 --grid 6 --threads 2 --out "$tmp/g6.json" >/dev/null 2>"$tmp/err6" ||
  fail "gtgen local --grid 6 exited non-zero: $(cat "$tmp/err6")"
grep -q "warning: this fixed 6-point grid misses the default interpolation tolerance" "$tmp/err6" ||
  fail "no warning for a coarse fixed grid: $(cat "$tmp/err6")"
echo "default F-4 grid: $points points, check-table within tolerance; --grid 6 warned"
