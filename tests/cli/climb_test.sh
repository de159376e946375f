#!/usr/bin/env bash
# `gtgen climb --aircraft f4 --min-time --json`: converged, final_time_s within
# 1 % of 321 s, the path from the initial to the final state, solve
# statistics; bad flags fail with a message naming the flag.
# Usage: climb_test.sh GTGEN_BINARY
set -u
gtgen=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! timeout 120 "$gtgen" climb --aircraft f4 --min-time --json >"$tmp/out.json" 2>"$tmp/err"; then
  echo "FAIL: gtgen climb exited non-zero: $(cat "$tmp/err")"
  exit 1
fi
source "$(dirname "$0")/json_check.sh"
check "converged" '.converged == true'
check "final time within 1 % of 321 s" '(.final_time_s - 321.0 | fabs) < 3.21'
check "path starts at the initial state" \
  '.path[0] | .t_s == 0 and .h_ft == 0 and (.v_ft_s - 424.26 | fabs) < 1e-9 and .w_lbf == 42000'
check "path ends at the final state at t_f" \
  '(.path[-1].h_ft - 65600 | fabs) < 0.01 and (.path[-1].v_ft_s - 968.148 | fabs) < 0.001
   and (.path[-1].t_s - .final_time_s | fabs) < 1e-6'
check "time increases along the path" '[.path[].t_s] as $t | [range(1; $t | length) | $t[.] > $t[. - 1]] | all'
check "solve statistics" '.solve | .iterations > 0 and .rhs_evaluations > 0 and .wall_s > 0
  and (.residual_history | length) > 1 and (.stages | length) >= 1'
check "the last stage's solve report" '.solve.tolerance as $tol | .solve.report
  | .termination == "converged" and .iterations > 0 and .residual_norm <= $tol
  and (.residual_history | length) == .iterations + 1
  and (.damping_history | length) == .iterations and (.step_history | length) == .iterations'
check "each stage's solve report" '[.solve.stages[] | .report.iterations == .iterations] | all'
check "fuel burnt (variable mass)" '.fuel_used_lbf > 1000 and .fuel_used_lbf < 10000'
expect_error() {  # description, expected text, args...
  local what=$1 text=$2
  shift 2
  if "$gtgen" "$@" >"$tmp/o" 2>"$tmp/e"; then
    echo "FAIL: $what: exit 0"
    fail=1
  elif ! grep -q -- "$text" "$tmp/e"; then
    echo "FAIL: $what: stderr lacks '$text': $(cat "$tmp/e")"
    fail=1
  else
    echo "ok: $what"
  fi
}
expect_error "--min-time required" "--min-time" climb --aircraft f4
expect_error "bad --rtol" "--rtol" climb --min-time --rtol 1
expect_error "bad --nodes" "nodes" climb --min-time --nodes 1
expect_error "non-numeric --initial-speed" "initial-speed" climb --min-time --initial-speed fast
expect_error "negative weight" "initial_weight_lbf" climb --min-time --initial-weight -5
expect_error "unknown aircraft" "nope" climb --min-time --aircraft nope
[ "$fail" -eq 0 ]
