#!/usr/bin/env bash
# `gtgen local --variable-mass` (report §2.11.1, weight as a state) on a small
# F-4 grid against the constant-weight table of the same grid: the weight
# falls along the nominal, the lighter aircraft flies further in the same
# time, the lift-off load factor is 1 at the initial weight, the gains keep
# their central-vs-exact agreement, the exact weight gain dC_L/dW is given at
# every gain point; a table with variable mass is refused by
# `gtgen simulate` (constant-weight model) with a message saying so, and an
# aircraft without specific_impulse_s is refused naming the field.
# Usage: variable_mass_test.sh GTGEN_BINARY
set -u
gtgen=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! timeout 150 "$gtgen" local --aircraft f4 --grid 6 --threads 2 --json >"$tmp/constant.json" 2>"$tmp/err"; then
  echo "FAIL: constant-weight gtgen local exited non-zero: $(cat "$tmp/err")"
  exit 1
fi
if ! timeout 150 "$gtgen" local --aircraft f4 --grid 6 --threads 2 --variable-mass \
    --out "$tmp/table.json" --json >"$tmp/out.json" 2>"$tmp/err"; then
  echo "FAIL: gtgen local --variable-mass exited non-zero: $(cat "$tmp/err")"
  exit 1
fi
source "$(dirname "$0")/json_check.sh"
constant_range=$(jq '.range_ft' "$tmp/constant.json")
constant_liftoff=$(jq '.liftoff_energy_ft' "$tmp/constant.json")
check "variable mass recorded" '.variable_mass == true and .options.variable_mass == true'
check "weight falls from 42000 lbf (F-4 Isp 1600 s)" \
  '.initial_weight_lbf == 42000 and .final_weight_lbf < 41000 and .final_weight_lbf > 20000'
check "weight at each gain point falls with energy" \
  '.gain_point_weight_lbf as $w | ($w | length) == 6 and $w[0] == 42000
   and ([range(1; 6) | $w[.] < $w[. - 1]] | all)'
# In flight a heavier aircraft needs more lift (level flight: dC_L/dW = 1/(q S)
# ~ 1e-6 /lbf at the dash); at the lift-off point (n = 1 on the ground) it
# would rather stay level longer, so there the gain is negative.
check "exact weight gain at every gain point: < 0 at lift-off, > 0 in flight" \
  '.gain_point_exact_dcl_dw_per_lbf as $g | ($g | length) == 6 and $g[0] < 0
   and ([$g[1:][] | . > 1e-7 and . < 1e-5] | all)'
check "longer range than at constant weight" ".range_ft > $constant_range"
check "lift-off energy moved from the constant-weight one" \
  "(.liftoff_energy_ft - $constant_liftoff | fabs) > 1"
check "Hamiltonian constant along the nominal" '.hamiltonian_drift < 1e-8'
check "central vs exact dC_L/dh >= 5 digits" \
  '[.gains[] | ((.dcl_dh_per_ft - .exact_dcl_dh_per_ft) / .exact_dcl_dh_per_ft | fabs) < 1e-5] | all'
check "central vs exact dC_L/dgamma >= 5 digits" \
  '[.gains[] | ((.dcl_dgamma_per_rad - .exact_dcl_dgamma_per_rad) / .exact_dcl_dgamma_per_rad | fabs) < 1e-5] | all'
check "one-sided quotients agree to >= 4 digits" \
  '[.gains[] | .agreement_digits_h >= 4 and .agreement_digits_gamma >= 4] | all'
if "$gtgen" simulate --table "$tmp/table.json" --altitude-offset 100 --json >"$tmp/o" 2>"$tmp/e"; then
  echo "FAIL: simulate accepted a variable-mass table"
  fail=1
elif ! grep -q "variable_mass" "$tmp/e"; then
  echo "FAIL: simulate's refusal does not name variable_mass: $(cat "$tmp/e")"
  fail=1
else
  echo "ok: simulate refuses a variable-mass table"
fi
if timeout 60 "$gtgen" local --aircraft seed-interceptor --grid 4 --variable-mass >"$tmp/o" 2>"$tmp/e"; then
  echo "FAIL: variable mass accepted without specific_impulse_s"
  fail=1
elif ! grep -q "specific_impulse_s" "$tmp/e" || ! grep -q "variable_mass" "$tmp/e"; then
  echo "FAIL: the refusal names neither field: $(cat "$tmp/e")"
  fail=1
else
  echo "ok: no specific_impulse_s refused"
fi
exit $fail
