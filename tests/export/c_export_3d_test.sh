#!/usr/bin/env bash
# The C99 export of a 3-D table (issue 17): `gtgen local --grid 6
# --heading-to-go-deg 0,5,10` exported with --format c compiles with `cc
# -std=c99 -Wall -Wextra -Werror -pedantic`; gtgen_eval(E, psi) reproduces
# `gtgen query --table T --heading-to-go-deg psi` to 1e-12 relative between
# knots and lattice headings, at negative headings (mirror symmetry) and at
# heading 0, and says GTGEN_HEADING_RANGE beyond the covered heading. The
# same table's `gtgen report` has the lattice's gains per heading, with data.
# Usage: c_export_3d_test.sh GTGEN SOURCE_DIR
set -euo pipefail
gtgen=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
start=$(date +%s)
"$gtgen" local --aircraft f4 --grid 6 --heading-to-go-deg 0,5,10 --threads 2 \
  --out "$tmp/t3.json" >/dev/null 2>"$tmp/err" || { echo "FAIL: gtgen local: $(cat "$tmp/err")"; exit 1; }
echo "3-D table: $(( $(date +%s) - start )) s"
"$gtgen" export --table "$tmp/t3.json" --format c --out "$tmp/c" 2>"$tmp/err" ||
  { echo "FAIL: export: $(cat "$tmp/err")"; exit 1; }
if grep -nE '\b(malloc|calloc|realloc|free|pow|sqrt|sin|cos|tan|atan2?|hypot|fabs)\s*\(' \
    "$tmp/c/gtgen_table.c"; then
  echo "FAIL: gtgen_table.c calls more than log/exp"; exit 1
fi
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -I"$tmp/c" -o "$tmp/eval" \
  "$src/tests/export/c_eval3_main.c" "$tmp/c/gtgen_table.c" -lm ||
  { echo "FAIL: the 3-D export does not compile"; exit 1; }
python3 - "$gtgen" "$tmp/t3.json" "$tmp/eval" <<'PY'
import json, math, subprocess, sys
gtgen, table, evaluator = sys.argv[1:]
doc = json.load(open(table))
dash = doc["dash"]["energy_ft"]
lo, hi = doc["valid_energy_to_go_ft"]
points = []
for k in range(25):  # between the knots in ln(energy-to-go), the upper part of the range
    d = math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * (0.35 + 0.65 * k / 24))
    for psi in (0.0, 2.5, -2.5, 7.0, -9.0):
        points.append((dash - d, psi))
out = subprocess.run([evaluator], input="".join(f"{e!r} {p!r}\n" for e, p in points),
                     capture_output=True, text=True, check=True).stdout.splitlines()
fails, worst, compared = [], 0.0, 0
def close(name, c, q):
    global worst, compared
    err = abs(c - q) / max(abs(q), 1e-300) if q != 0 else abs(c)
    worst = max(worst, err); compared += 1
    if err > 1e-12: fails.append(f"{name}: C {c!r} query {q!r} ({err:.2e})")
for (e, psi), line in zip(points, out):
    rc, *v = line.split()
    v = [float(x) for x in v]
    r = subprocess.run([gtgen, "query", "--table", table, "--energy-to-go", repr(dash - e),
                        "--heading-to-go-deg", repr(psi), "--json"], capture_output=True, text=True)
    if r.returncode != 0:
        if int(rc) != 4: fails.append(f"E {e} psi {psi}: query {r.stderr.strip()} but C code {rc}")
        continue
    q = json.loads(r.stdout)
    if int(rc) != 0: fails.append(f"E {e} psi {psi}: C code {rc} inside the range")
    close(f"u_v at {e}, {psi}", v[0], q["u_v"])
    close(f"u_h at {e}, {psi}", v[1], q["u_h"])
    if psi == 0.0: continue  # heading 0: query's other fields are the symmetric table's
    close(f"h_ft at {e}, {psi}", v[2], q["h_ft"])
    close(f"gamma_rad at {e}, {psi}", v[3], q["gamma_rad"])
    cl = math.hypot(v[0], v[1])
    for k, key in enumerate(["dcl_dh_per_ft", "dcl_dgamma_per_rad", "dcl_dpsi_per_rad"]):
        close(f"{key} at {e}, {psi}", (v[0] * v[4 + k] + v[1] * v[7 + k]) / cl, q[key])
# Beyond the covered heading: GTGEN_HEADING_RANGE.
rc = subprocess.run([evaluator], input=f"{dash - hi!r} 40\n", capture_output=True, text=True,
                    check=True).stdout.split()[0]
if rc != "4": fails.append(f"heading 40 deg: code {rc}, expected 4 (GTGEN_HEADING_RANGE)")
if compared < 200: fails.append(f"only {compared} values compared (the lattice covers too little)")
print(f"3-D: {len(points)} points, {compared} values compared, worst relative difference {worst:.3g}")
for f in fails[:20]: print("FAIL:", f)
sys.exit(1 if fails else 0)
PY

"$gtgen" report --table "$tmp/t3.json" --out "$tmp/report" --altitude-offsets 1000 2>"$tmp/err" ||
  { echo "FAIL: gtgen report of the 3-D table: $(cat "$tmp/err")"; exit 1; }
python3 - "$tmp/report/index.html" "$tmp/t3.json" <<'PY'
import json, re, sys
html, doc = open(sys.argv[1]).read(), json.load(open(sys.argv[2]))
headings = doc["lattice"]["headings_deg"]
fails = []
for p in ["plot-lattice-gain-h", "plot-lattice-gain-gamma", "plot-lattice-gain-psi"]:
    m = re.search(r'<svg[^>]*id="%s".*?</svg>' % p, html, re.S)
    if not m: fails.append(f"{p} missing"); continue
    lines = [len(x.split()) for x in re.findall(r'<polyline[^>]*points="([^"]*)"', m.group(0))]
    curves = len(re.findall(r"psi = [-0-9.]+ deg", m.group(0)))
    if curves < 2 or len([n for n in lines if n >= 50]) < 2 or m.group(0).count("<circle") < 6:
        fails.append(f"{p}: {curves} curves in the legend, lines {lines}")
print(f"3-D report: lattice plots checked ({len(headings)} headings in the table)")
for f in fails: print("FAIL:", f)
sys.exit(1 if fails else 0)
PY
