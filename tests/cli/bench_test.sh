#!/usr/bin/env bash
# `gtgen bench --json` on a 4-point F-4 grid: every figure of docs/benchmarks.md
# is printed, positive, and consistent (4 grid points x 4 perturbations; the
# tables' chord steps cheaper in integrations and Jacobians than Newton; both
# methods' central quotients close to the exact gains). No timing is asserted.
# Usage: bench_test.sh GTGEN_BINARY
set -u
gtgen=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! timeout 240 "$gtgen" bench --aircraft f4 --grid 4 --json >"$tmp/out.json" 2>"$tmp/err"; then
  echo "FAIL: gtgen bench exited non-zero: $(cat "$tmp/err")"
  exit 1
fi
source "$(dirname "$0")/json_check.sh"
check "figures present and positive" \
  '[.neighbor_solve_median_s, .neighbor_solve_max_s, .neighbor_integration_equivalents,
    .nominal_s, .nominal_threaded_s, .table_local_s, .min_time_climb_s, .newton_neighbor.solve_median_s,
    .newton_neighbor.integration_equivalents] | all(. > 0)'
check "the nominal with its arcs on 2 threads is bit-identical to 1 thread" \
  '.nominal_threaded_identical == true and .table_local_threads == 2'
check "16 neighbor solves (4 points x +-h, +-gamma)" '.neighbor_solves == 16'
check "the tables solve neighbors by chord steps, at most 4 (median)" \
  '.neighbor_method == "chord" and .neighbor_newton_iterations_median <= 4
   and .newton_neighbor.iterations_median <= 4'
check "chord steps need fewer integrations and Jacobians than Newton" \
  '.neighbor_integration_equivalents < .newton_neighbor.integration_equivalents
   and .neighbor_jacobian_evaluations_median * 4 < .newton_neighbor.jacobian_evaluations_median'
check "central quotients near the exact gains (both methods, median < 1e-6)" \
  '[.neighbor_central_vs_exact.dh_median, .neighbor_central_vs_exact.dgamma_median,
    .newton_neighbor.central_vs_exact.dh_median, .newton_neighbor.central_vs_exact.dgamma_median]
   | all(. < 1e-6)'
check "minimum-time climb within 1 % of 321 s" '(.min_time_climb_final_time_s - 321 | fabs) < 3.21'
exit $fail
