#!/usr/bin/env bash
# `gtgen accuracy` on a tiny grid and sweep (F-4, 3 grid points): the JSON has
# the fields of every setting, the one-sided quotients agree to >= 4 digits at
# every point at the default steps (Δh = 0.05 ft, Δγ = 1e-7 rad, rtol 1e-11),
# and the central quotient is closer to the exact gain at Δh = 0.05 ft than at
# Δh = 5 ft (truncation error ∝ Δh²). Usage: accuracy_test.sh GTGEN_BINARY
set -u
gtgen=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! timeout 120 "$gtgen" accuracy --aircraft f4 --grid 3 --threads 2 --delta-h-list 5,0.05 \
    --delta-gamma-list 1e-7 --rtol-list 1e-11 --json >"$tmp/out.json" 2>"$tmp/err"; then
  echo "FAIL: gtgen accuracy exited non-zero: $(cat "$tmp/err")"
  exit 1
fi
source "$(dirname "$0")/json_check.sh"
check "fields of every setting" '[.base, .delta_h_sweep[], .delta_gamma_sweep[], .rtol_sweep[]]
  | length == 5 and all(.ok == true and (.wall_s | type) == "number"
      and all(.h, .gamma; has("agreement_digits_median") and has("agreement_digits_min")
          and has("central_vs_exact_median") and has("central_vs_exact_max")))'
check "3 grid points" '.grid_points == 3 and (.base.h.agreement_digits | length) == 3'
check "default steps: >= 4 agreement digits at every point (h)" \
  '.base.h.agreement_digits | all(. >= 4)'
check "default steps: >= 4 agreement digits at every point (gamma)" \
  '.base.gamma.agreement_digits | all(. >= 4)'
check "sweep rows carry the swept step" \
  '[.delta_h_sweep[].delta_h_ft] == [5, 0.05] and .delta_gamma_sweep[0].delta_gamma_rad == 1e-7'
check "central vs exact: smaller at 0.05 ft than at 5 ft (max and median)" \
  '.delta_h_sweep[1].h.central_vs_exact_max < .delta_h_sweep[0].h.central_vs_exact_max
   and .delta_h_sweep[1].h.central_vs_exact_median < .delta_h_sweep[0].h.central_vs_exact_median'
check "the Δh = 0.05 row is the default setting (same solves, same digits)" \
  '.delta_h_sweep[1].h.agreement_digits == .base.h.agreement_digits'
[ "$fail" -eq 0 ]
