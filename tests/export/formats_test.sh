#!/usr/bin/env bash
# `gtgen export --table` in every format and `gtgen query --clamp` (issue 17,
# docs/formats.md): the JSON's spline coefficients evaluate to what `gtgen
# query` answers, the CSV's '#' metadata lines, bad flags named.
# Usage: formats_test.sh GTGEN SOURCE_DIR
set -uo pipefail
gtgen=$1
src=$2
table="$src/tests/data/golden/f4_grid40.json"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
bad() { fail=$((fail + 1)); echo "FAIL: $*"; }

"$gtgen" export --table "$table" --format json --out "$tmp/t.json" 2>"$tmp/err" ||
  bad "export json: $(cat "$tmp/err")"
"$gtgen" export --table "$table" --format csv --out "$tmp/t.csv" 2>"$tmp/err" ||
  bad "export csv: $(cat "$tmp/err")"
"$gtgen" export --table "$table" --format csv >"$tmp/stdout.csv" 2>"$tmp/err" ||
  bad "export csv to stdout: $(cat "$tmp/err")"
cmp -s "$tmp/t.csv" "$tmp/stdout.csv" || bad "csv to --out and to stdout differ"

python3 - "$gtgen" "$table" "$tmp/t.json" "$tmp/t.csv" <<'PY' || fail=$((fail + 1))
import bisect, json, math, subprocess, sys
gtgen, table, exported, csv = sys.argv[1:]
orig, doc = json.load(open(table)), json.load(open(exported))
fails = []
sp = doc["splines"]
knots = sp["knots"]
def spline(f, s):  # docs/formats.md: the cubic of the interval from the knot data
    y, d, m = sp[f]["values"], sp[f]["first_derivatives"], sp[f]["second_derivatives"]
    i = min(max(bisect.bisect_right(knots, s) - 1, 0), len(knots) - 2)
    h, t = knots[i + 1] - knots[i], s - knots[i]
    return ((t * (m[i + 1] - m[i]) / (6 * h) + 0.5 * m[i]) * t + d[i]) * t + y[i]
for f in ["cl", "h_ft", "gamma_rad", "dcl_dh_per_ft", "dcl_dgamma_per_rad"]:
    if len(sp[f]["first_derivatives"]) != len(knots):
        fails.append(f"{f}: {len(sp[f]['first_derivatives'])} first derivatives, {len(knots)} knots")
for k in range(len(knots) - 1):
    s = 0.5 * (knots[k] + knots[k + 1])
    q = json.loads(subprocess.run([gtgen, "query", "--table", exported, "--energy-to-go",
                                   repr(math.exp(s)), "--json"], capture_output=True, text=True,
                                  check=True).stdout)
    for f in ["cl", "dcl_dh_per_ft"]:
        v = spline(f, s)
        if abs(v - q[f]) > 1e-10 * max(abs(q[f]), 1e-300):
            fails.append(f"{f} at s = {s}: coefficients give {v!r}, query {q[f]!r}")
if doc["gains"] != orig["gains"]:
    fails.append("the exported JSON's gains differ from the table's")
lines = open(csv).read().splitlines()
meta = [l for l in lines if l.startswith("#")]
rows = [l for l in lines if not l.startswith("#")]
for part in ["# format gtgen-gain-table-csv 1", "# aircraft ", "# job_id -", "# options {",
             "# dash {", "# spline_variable s = ln(energy_to_go_ft)", "# valid_energy_to_go_ft [",
             "# table_rule fixed", "# interpolation_error not estimated"]:
    if not any(l.startswith(part) for l in meta):
        fails.append(f"csv lacks '{part}'")
if json.loads(next(l for l in meta if l.startswith("# options "))[10:]) != orig["options"]:
    fails.append("csv options differ from the table's")
if not rows or not rows[0].startswith("index,energy_ft,") or len(rows) - 1 != len(orig["gains"]):
    fails.append(f"csv: {len(rows) - 1} rows for {len(orig['gains'])} grid points")
for f in fails: print("FAIL:", f)
sys.exit(1 if fails else 0)
PY

# --clamp: the nearest end, said so; without it OUT_OF_RANGE.
hi=$(python3 -c "import json,sys; print(repr(json.load(open(sys.argv[1]))['valid_energy_to_go_ft'][1]))" "$table")
"$gtgen" query --table "$table" --energy-to-go 1e9 --clamp --json >"$tmp/q.json" 2>"$tmp/err" ||
  bad "query --clamp: $(cat "$tmp/err")"
python3 -c "
import json, sys
q = json.load(open(sys.argv[1]))
assert q['clamped'] is True and q['energy_to_go_ft'] == float(sys.argv[2]), q
assert q['requested_energy_to_go_ft'] == 1e9, q" "$tmp/q.json" "$hi" || bad "query --clamp JSON"
"$gtgen" query --table "$table" --energy-to-go 1e9 --clamp >"$tmp/q.txt" 2>&1 || bad "query --clamp text"
grep -q "clamped" "$tmp/q.txt" || bad "query --clamp text does not say clamped: $(cat "$tmp/q.txt")"
"$gtgen" query --table "$table" --energy-to-go 1000 --clamp --json >"$tmp/q2.json" || bad "query --clamp inside"
python3 -c "import json,sys; assert json.load(open(sys.argv[1]))['clamped'] is False" "$tmp/q2.json" ||
  bad "query --clamp inside the range says clamped"
"$gtgen" query --table "$table" --energy-to-go 1e9 >/dev/null 2>"$tmp/err" && bad "query outside the range succeeded"
grep -q "outside the table's range" "$tmp/err" || bad "query outside: $(cat "$tmp/err")"

# Bad input: exit 2 naming the flag; a missing file: exit 3.
expect() {
  local rc=$1 text=$2; shift 2
  "$@" >/dev/null 2>"$tmp/err"
  local got=$?
  [ "$got" -eq "$rc" ] && grep -qF -- "$text" "$tmp/err" ||
    bad "$* : exit $got (expected $rc), stderr: $(cat "$tmp/err")"
}
expect 2 "--out" "$gtgen" export --table "$table" --format c
expect 2 "--table" "$gtgen" export 1 --table "$table" --format json
expect 2 "--table" "$gtgen" export --format json
expect 2 "--format" "$gtgen" export --table "$table" --format xml
expect 3 "--table" "$gtgen" export --table "$tmp/missing.json" --format csv
expect 2 "--out" "$gtgen" report --table "$table"
expect 3 "--table" "$gtgen" report --table "$tmp/missing.json" --out "$tmp/r"
[ "$fail" -eq 0 ] && echo "formats: all checks passed"
exit $((fail > 0))
