#!/usr/bin/env bash
# `gtgen report --table` of the default F-4 table (issue 17) rendered in
# headless Chromium: every plot
# the issue lists is on the page with drawn data (points counted in the
# rendered DOM, some against the table: one marker per grid point and kind),
# the closed-loop table has its four starts with numbers, nothing is loaded
# from the network, and the screenshot is written and not blank. The page and
# the screenshot stay in ARTIFACT_DIR (under the build folder) for CI.
# Usage: report_test.sh GTGEN SOURCE_DIR ARTIFACT_DIR
set -euo pipefail
gtgen=$1
src=$2
artifacts=$3
rm -rf "$artifacts"
mkdir -p "$artifacts"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
browser=$(command -v chromium || command -v chromium-browser || true)
[ -n "$browser" ] || { echo "FAIL: chromium is not installed (scripts/install-deps.sh installs it)"; exit 1; }

# The default F-4 job's table (error-controlled grid), made here.
start=$(date +%s)
table="$artifacts/f4_default_table.json"
timeout 300 "$gtgen" local --aircraft f4 --threads 2 --out "$table" >/dev/null 2>"$tmp/err" ||
  { echo "FAIL: gtgen local (the default F-4 table): $(cat "$tmp/err")"; exit 1; }
echo "gtgen local (default F-4): $(( $(date +%s) - start )) s"
start=$(date +%s)
"$gtgen" report --table "$table" --out "$artifacts/f4" 2>"$tmp/err" ||
  { echo "FAIL: gtgen report: $(cat "$tmp/err")"; exit 1; }
echo "gtgen report: $(( $(date +%s) - start )) s"
page="$artifacts/f4/index.html"
[ -s "$page" ] || { echo "FAIL: $page not written"; exit 1; }

chrome() {
  timeout 120 "$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --user-data-dir="$tmp/profile" "$@" 2>>"$tmp/chromium.log"
}
chrome --window-size=1366,7200 --screenshot="$artifacts/f4/screenshot.png" "file://$page" ||
  { echo "FAIL: chromium --screenshot: $(tail -5 "$tmp/chromium.log")"; exit 1; }
chrome --dump-dom "file://$page" >"$artifacts/f4/dom.html" ||
  { echo "FAIL: chromium --dump-dom: $(tail -5 "$tmp/chromium.log")"; exit 1; }

python3 - "$page" "$artifacts/f4/dom.html" "$artifacts/f4/screenshot.png" "$table" <<'PY'
import json, re, struct, sys, zlib
page, dom_path, png, table = sys.argv[1:]
html, dom = open(page).read(), open(dom_path).read()
doc = json.load(open(table))
grid = len(doc["gains"])
fails = []
# Self-contained: no src/href to anything (the svg namespace is not a load).
for m in re.finditer(r'\b(src|href)\s*=\s*"([^"]*)"', html):
    fails.append(f"the page references {m.group(2)}")
if "<script" in html:
    fails.append("the page has a script")
plots = {}
for m in re.finditer(r'<svg[^>]*class="plot"[^>]*id="([^"]+)".*?</svg>', dom, re.S):
    data = re.search(r'<g class="data">(.*?)</g>', m.group(0), re.S)
    body = data.group(1) if data else ""
    circles = len(re.findall(r"<circle", body))
    lines = [len(p.split()) for p in re.findall(r'<polyline[^>]*points="([^"]*)"', body)]
    plots[m.group(1)] = (circles, lines)
expected = ["plot-envelope", "plot-h", "plot-gamma", "plot-load-factor", "plot-cl",
            "plot-gain-h-energy", "plot-gain-gamma-energy", "plot-gain-h-lnetg",
            "plot-gain-gamma-lnetg", "plot-agreement-digits", "plot-exact-vs-quotient",
            "plot-closed-loop-p1000", "plot-closed-loop-p5000", "plot-closed-loop-p15000",
            "plot-closed-loop-m5000"]
for p in expected:
    if p not in plots:
        fails.append(f"{p}: not on the rendered page"); continue
    circles, lines = plots[p]
    if circles + sum(lines) < 10:
        fails.append(f"{p}: {circles} markers, lines {lines}: no data drawn")
def need(p, circles=None, min_lines=0, min_line_points=0):
    if p not in plots: return
    c, lines = plots[p]
    if circles is not None and c != circles:
        fails.append(f"{p}: {c} markers drawn, expected {circles}")
    long_lines = [n for n in lines if n >= min_line_points]
    if len(long_lines) < min_lines:
        fails.append(f"{p}: lines {lines}, expected {min_lines} of >= {min_line_points} points")
need("plot-envelope", circles=grid + 1, min_lines=4, min_line_points=10)  # + the dash point
for p in ["plot-h", "plot-gamma", "plot-load-factor", "plot-cl"]:
    need(p, circles=grid, min_lines=1, min_line_points=100)
for p in ["plot-gain-h-energy", "plot-gain-gamma-energy", "plot-gain-h-lnetg", "plot-gain-gamma-lnetg"]:
    need(p, circles=2 * grid, min_lines=2, min_line_points=100)  # quotients and exact gains
need("plot-agreement-digits", circles=2 * grid, min_lines=2, min_line_points=grid)
for p in expected[-4:]:
    need(p, min_lines=3, min_line_points=10)  # nominal, guided, optimal
# Axes have ticks and labels, each plot a legend.
for m in re.finditer(r'<svg[^>]*class="plot".*?</svg>', dom, re.S):
    svg = m.group(0)
    if len(re.findall(r'<g class="ticks"', svg)) != 1 or svg.count("<text") < 8:
        fails.append("a plot without tick labels")
    if 'class="legend"' not in svg:
        fails.append("a plot without a legend")
# The closed-loop table: four starts, numbers, no failure rows.
section = re.search(r'<section id="closed-loop">(.*?)</section>', dom, re.S)
rows = re.findall(r"<tr>(<td>.*?)</tr>", section.group(1), re.S) if section else []
if len(rows) != 4 or 'class="failure"' in (section.group(1) if section else ""):
    fails.append(f"closed-loop table: {len(rows)} rows of 4 (or a failure)")
for r in rows:
    cells = re.findall(r"<td>([^<]*)</td>", r)
    try:
        [float(c) for c in cells]
    except ValueError:
        fails.append(f"closed-loop row not numeric: {cells}")
for part in ["Parameters, solve statistics, timings", "interpolation error", "grid_points",
             "interpolation_error", "tolerance"]:
    if part not in dom:
        fails.append(f"the page lacks '{part}'")
# The screenshot: a PNG of the page's size with more than a blank page's content.
data = open(png, "rb").read()
if data[:8] != b"\x89PNG\r\n\x1a\n":
    fails.append("screenshot is not a PNG")
else:
    width, height = struct.unpack(">II", data[16:24])
    idat, pos = b"", 8
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"IDAT": idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    raw = zlib.decompress(idat)
    distinct = len(set(raw[::7]))
    ink = sum(1 for b in raw[::97] if b not in (0, 255)) / len(raw[::97])
    print(f"screenshot {width}x{height}, {len(data)} bytes, {distinct} distinct byte values, "
          f"{ink:.3f} non-white samples")
    if width < 1000 or distinct < 32 or ink < 0.005:
        fails.append("the screenshot is blank")
total = sum(c + sum(l) for c, l in plots.values())
print(f"{len(plots)} plots, {total} drawn points")
for f in fails: print("FAIL:", f)
sys.exit(1 if fails else 0)
PY
echo "report: all checks passed; artifacts in $artifacts/f4"
