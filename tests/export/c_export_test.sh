#!/usr/bin/env bash
# The C99 export (issue 17): `gtgen export --table T --format c` of a table
# compiles with `cc -std=c99 -Wall -Wextra -Werror -pedantic`, and its
# gtgen_eval reproduces `gtgen query --table T` to 1e-12 relative at 500
# energies of the golden F-4 grid-40 table (ln(energy-to-go) axis, natural
# ends) and at 200 of the same points read as an error-controlled table
# (log-linear axis, not-a-knot ends); outside the range its return codes and
# values are those of `gtgen query --clamp`. Then gtgen_guided_cl flown from
# +5000, +15000 and -5000 ft
# closed loop (c_closed_loop) gives `gtgen simulate`'s range to 1e-6 relative.
# Usage: c_export_test.sh GTGEN C_CLOSED_LOOP SOURCE_DIR
set -euo pipefail
gtgen=$1
closed_loop=$2
src=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cc_flags=(-std=c99 -Wall -Wextra -Werror -pedantic -O2)
golden="$src/tests/data/golden/f4_grid40.json"

# The same grid points as an error-controlled table: sigma axis, not-a-knot ends.
python3 - "$golden" "$tmp/loglinear.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
d["energy_grid"] = {"rule": "tolerance", "spline_ends": "not_a_knot",
                    "axis": {"kind": "log_linear", "delta_c_ft": 15602.1}}
json.dump(d, open(sys.argv[2], "w"))
PY

check_table() {
  local table=$1 name=$2 count=$3 dir="$tmp/$2"
  "$gtgen" export --table "$table" --format c --out "$dir" 2>"$tmp/err" ||
    { echo "FAIL: export $name: $(cat "$tmp/err")"; exit 1; }
  for f in gtgen_table.h gtgen_table.c; do
    [ -s "$dir/$f" ] || { echo "FAIL: $name: $f not written"; exit 1; }
  done
  # Nothing of libm but log/exp, no allocation.
  if grep -nE '\b(malloc|calloc|realloc|free|pow|sqrt|sin|cos|tan|atan2?|fabs|floor|ceil)\s*\(' \
      "$dir/gtgen_table.c"; then
    echo "FAIL: $name: gtgen_table.c calls more than log/exp"; exit 1
  fi
  grep -q "static const double gtgen_knots" "$dir/gtgen_table.c" ||
    { echo "FAIL: $name: no static const knots"; exit 1; }
  cc "${cc_flags[@]}" -I"$dir" -o "$dir/eval" "$src/tests/export/c_eval_main.c" \
    "$dir/gtgen_table.c" -lm || { echo "FAIL: $name: the export does not compile"; exit 1; }
  python3 - "$gtgen" "$table" "$dir/eval" "$dir/gtgen_table.h" "$name" "$count" <<'PY'
import json, math, re, subprocess, sys
gtgen, table, evaluator, header, name, count = sys.argv[1:]
doc = json.load(open(table))
dash = doc["dash"]["energy_ft"]
lo, hi = doc["valid_energy_to_go_ft"]
n = int(count)
# Evenly in ln(energy-to-go) (dense near the dash point, where the gains grow)
# and a few knots exactly; energies as the C computes energy-to-go from them.
deltas = [math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * k / (n - 1)) for k in range(n)]
energies = [dash - d for d in deltas]
energies[0], energies[-1] = dash - lo, dash - hi
outside = [dash - hi - 500.0, dash - lo + 0.5]  # below and above the table's energies
out = subprocess.run([evaluator], input="\n".join(repr(e) for e in energies + outside) + "\n",
                     capture_output=True, text=True, check=True).stdout.split("\n")
keys = ["cl", "h_ft", "gamma_rad", "dcl_dh_per_ft", "dcl_dgamma_per_rad"]
limits = {m.group(1): float(m.group(2)) for m in
          re.finditer(r"#define (GTGEN_\w+) ([-+0-9.eE]+)\n", open(header).read())}
def query(delta, clamp=False):
    cmd = [gtgen, "query", "--table", table, "--energy-to-go", repr(delta), "--json"]
    r = subprocess.run(cmd + (["--clamp"] if clamp else []), capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"FAIL: {name}: {' '.join(cmd)}: {r.stderr}")
    return json.loads(r.stdout)
worst, fails = 0.0, 0
from concurrent.futures import ThreadPoolExecutor
with ThreadPoolExecutor(4) as pool:  # 500 processes of gtgen query
    answers = list(pool.map(lambda e: query(dash - e), energies))
for k, e in enumerate(energies):
    rc, *v = out[k].split()
    v = [float(x) for x in v]
    q = answers[k]
    if int(rc) != 0:
        fails += 1; print(f"FAIL: {name}: gtgen_eval({e!r}) = {rc} inside the range")
    for j, key in enumerate(keys):
        ref = q[key]
        err = abs(v[j] - ref) / max(abs(ref), 1e-300) if ref != 0 else abs(v[j])
        worst = max(worst, err)
        if err > 1e-12:
            fails += 1; print(f"FAIL: {name}: E = {e!r}: {key} C {v[j]!r} query {ref!r} ({err:.2e})")
    # The law: C_L* + k_h 1000 ft + k_gamma 0.01 rad, clamped to C_Lmax.
    law = q["cl"] + q["dcl_dh_per_ft"] * 1000.0 + q["dcl_dgamma_per_rad"] * 0.01
    law = max(-limits["GTGEN_CL_MAX"], min(limits["GTGEN_CL_MAX"], law))
    if abs(v[5] - law) > 1e-9 * (abs(q["cl"]) + abs(q["dcl_dh_per_ft"]) * 1000 + 1):
        fails += 1; print(f"FAIL: {name}: E = {e!r}: gtgen_guided_cl {v[5]!r} != {law!r}")
# Outside: codes 1 (below) and 2 (above), values those of `gtgen query --clamp`.
for k, (e, code) in enumerate(zip(outside, (1, 2))):
    rc, *v = out[n + k].split()
    q = query(dash - e, clamp=True)
    if int(rc) != code or not q["clamped"]:
        fails += 1; print(f"FAIL: {name}: E = {e!r}: code {rc}, clamped {q['clamped']}")
    for j, key in enumerate(keys):
        if abs(float(v[j]) - q[key]) > 1e-12 * max(abs(q[key]), 1e-300):
            fails += 1; print(f"FAIL: {name}: E = {e!r} (outside): {key} {v[j]} != {q[key]!r}")
r = subprocess.run([gtgen, "query", "--table", table, "--energy-to-go", repr(hi * 2), "--json"],
                   capture_output=True, text=True)
if r.returncode == 0:
    fails += 1; print(f"FAIL: {name}: query outside the range without --clamp succeeded")
print(f"{name}: {n} energies, worst relative difference C vs query {worst:.3g}")
sys.exit(1 if fails else 0)
PY
}
check_table "$golden" ln_natural 500
check_table "$tmp/loglinear.json" loglinear_notaknot 200

# Closed loop: the C law against gtgen simulate (the table's law), same start.
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -fPIC -shared -o "$tmp/libgtgen_table.so" \
  -I"$tmp/ln_natural" "$tmp/ln_natural/gtgen_table.c" -lm
for offset in 5000 15000 -5000; do
  "$gtgen" simulate --table "$golden" --altitude-offset "$offset" --json >"$tmp/sim.json"
  "$closed_loop" "$golden" "$tmp/libgtgen_table.so" "$offset" >"$tmp/c.json"
  python3 - "$tmp/sim.json" "$tmp/c.json" "$offset" <<'PY'
import json, sys
sim, c, offset = json.load(open(sys.argv[1])), json.load(open(sys.argv[2])), sys.argv[3]
g, gc = sim["guided_range_ft"], c["guided_range_ft"]
rel = abs(gc - g) / abs(g)
print(f"closed loop from {offset} ft: simulate {g!r} ft, C law {gc!r} ft, relative {rel:.3g}, "
      f"{c['c_law_calls']} calls of gtgen_guided_cl")
if c["c_law_calls"] < 100 or not rel <= 1e-6:
    sys.exit("FAIL: the C law's closed-loop range differs from gtgen simulate's")
PY
done
echo "c_export: all checks passed"
