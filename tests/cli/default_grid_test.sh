#!/usr/bin/env bash
# The default F-4 table (error-controlled grid, issue 15): it is made, meets
# its tolerance with at most 60 points, its knots' energies-to-go strictly
# decrease (a grid energy off its target once put two knots out of order and
# failed the default job), and `gtgen check-table` at 200 energies between the
# knots finds every spline within the tolerance; it gives no warning, and a
# coarse fixed grid (--grid 6) does (issue 20); its closed loop from zero
# offset stays within the range-deficit threshold (no warning). Flown closed
# loop from +5 000 ft at lift-off it gives the converged table's figures
# (78.96 ft, 6.739 ft: tables 10x and 100x tighter agree;
# docs/numerical-results.md), so a change of the table that moved the closed
# loop fails here.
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
# Converged closed loop from +5 000 ft (the law's own error; the figure of an
# accurate table, whatever its grid).
kConvergedMaxDh=78.96
kConvergedDeficit=6.739
timeout 300 "$gtgen" simulate --table "$tmp/t.json" --altitude-offset 5000 --json >"$tmp/sim5000.json" \
  2>"$tmp/err_sim" || fail "simulate +5000 exited non-zero: $(cat "$tmp/err_sim")"
jq -e --argjson dh "$kConvergedMaxDh" --argjson dr "$kConvergedDeficit" \
  '((.max_altitude_difference_ft - $dh) | fabs) <= 1.0 and ((.range_deficit_ft - $dr) | fabs) <= 0.1' \
  "$tmp/sim5000.json" >/dev/null ||
  fail "closed loop from +5000 ft: $(jq -c '{max_altitude_difference_ft, range_deficit_ft}' "$tmp/sim5000.json") (converged: $kConvergedMaxDh ft, $kConvergedDeficit ft)"
[ -s "$tmp/err_local" ] && fail "the default table warned: $(cat "$tmp/err_local")"
# Its closed loop from zero offset is well within the range-deficit threshold
# (no warning; closed_loop_warning_test.sh: a --grid 8 table is warned about).
timeout 300 "$gtgen" simulate --table "$tmp/t.json" --json >"$tmp/sim.json" 2>"$tmp/err_sim" ||
  fail "gtgen simulate of the default table exited non-zero: $(cat "$tmp/err_sim")"
jq -e '.range_deficit_large == false and .range_deficit_fraction < 0.005' "$tmp/sim.json" >/dev/null ||
  fail "the default table's closed loop: $(jq -c '{range_deficit_fraction, range_deficit_large}' "$tmp/sim.json")"
[ -s "$tmp/err_sim" ] && fail "simulate of the default table warned: $(cat "$tmp/err_sim")"
deficit=$(jq '.range_deficit_fraction' "$tmp/sim.json")
timeout 300 "$gtgen" local --aircraft f4 --grid 6 --threads 2 --out "$tmp/g6.json" >/dev/null 2>"$tmp/err6" ||
  fail "gtgen local --grid 6 exited non-zero: $(cat "$tmp/err6")"
grep -q "warning: this fixed 6-point grid misses the default interpolation tolerance" "$tmp/err6" ||
  fail "no warning for a coarse fixed grid: $(cat "$tmp/err6")"
echo "default F-4 grid: $points points, check-table within tolerance, closed-loop deficit $deficit of the range; +5000 ft closed loop $(jq -c '[.max_altitude_difference_ft, .range_deficit_ft]' "$tmp/sim5000.json"); --grid 6 warned"
