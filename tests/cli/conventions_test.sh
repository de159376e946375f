#!/usr/bin/env bash
# The command-line conventions of the three programs (issue 20, docs/cli.md):
#  - `--help` of gtgen, of every gtgen sub-command, of gtgen-coordinator and
#    gtgen-worker: exit 0, on stdout, nothing on stderr, defaults with units;
#  - `--version` of the three: exit 0, "PROGRAM 0.1.0 (git ...)" on stdout;
#  - an unknown flag or a stray argument: exit 2, one line on stderr naming it;
#  - `gtgen submit` with no arguments: exit 2, no job;
#  - the exit codes of the convention: 2 bad input, 3 not found, 4 coordinator
#    unreachable (within 5 s, with a hint), 1 (a coordinator that cannot
#    start: its address taken) and 5 (a call without the required token);
#  - `gtgen jobs` against a port with nothing listening: exit 4 in < 5 s.
#  - docs/cli.md documents every flag the programs' --help shows, and
#    README.md names every sub-command.
# Usage: conventions_test.sh GTGEN GTGEN_COORDINATOR GTGEN_WORKER SOURCE_DIR
set -u
gtgen=$1
coordinator=$2
worker=$3
src=$4
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0
ok() { pass=$((pass + 1)); }
bad() { fail=$((fail + 1)); echo "FAIL: $*"; }

# expect RC TEXT_ON_STDERR COMMAND...: exit status RC and TEXT (grep -F) in
# the first line of stderr; one line on stderr unless RC is 0 or 4.
expect() {
  local rc=$1 text=$2
  shift 2
  timeout 60 "$@" >"$tmp/out" 2>"$tmp/err"
  local got=$?
  local lines
  lines=$(grep -c . "$tmp/err")
  if [ "$got" -ne "$rc" ]; then
    bad "$* : exit $got, expected $rc: $(head -n 3 "$tmp/err")"
  elif [ -n "$text" ] && ! head -n 1 "$tmp/err" | grep -qF -- "$text"; then
    bad "$* : stderr lacks '$text': $(head -n 3 "$tmp/err")"
  elif [ "$rc" -ne 0 ] && [ "$rc" -ne 4 ] && [ "$lines" -ne 1 ]; then
    bad "$* : $lines lines on stderr: $(cat "$tmp/err")"
  else
    ok
  fi
}

# help PROGRAM... : exit 0, usage on stdout, stderr empty.
help() {
  timeout 20 "$@" --help >"$tmp/out" 2>"$tmp/err"
  local got=$?
  if [ "$got" -ne 0 ] || [ -s "$tmp/err" ] || ! grep -q "^Usage:" "$tmp/out"; then
    bad "$* --help: exit $got, stdout $(head -c 200 "$tmp/out"), stderr $(cat "$tmp/err")"
  else
    ok
  fi
}

# The commands gtgen --help lists (two-space indent, a name, a summary).
timeout 20 "$gtgen" --help >"$tmp/top" 2>"$tmp/err" || bad "gtgen --help: exit $?"
[ -s "$tmp/err" ] && bad "gtgen --help wrote on stderr: $(cat "$tmp/err")"
commands=$(sed -n 's/^  \([a-z][a-z-]*\)  .*/\1/p' "$tmp/top")
for c in local check-table simulate envelope climb accuracy bench submit watch status jobs \
         cancel query export; do
  printf '%s\n' $commands | grep -qx "$c" || bad "gtgen --help does not list $c"
done
for c in $commands; do
  help "$gtgen" "$c"
  # Every flag of the command's help is in docs/cli.md; the command is in README.md.
  for flag in $(grep -oE -- '--[a-z][a-z-]*' "$tmp/out" | sort -u); do
    grep -qF -- "\`$flag" "$src/docs/cli.md" || bad "docs/cli.md does not document gtgen $c $flag"
  done
  grep -qE "gtgen $c\b|\| $c\b" "$src/README.md" || bad "README.md does not name gtgen $c"
done
for p in "$coordinator" "$worker"; do
  help "$p"
  for flag in $(grep -oE -- '--[a-z][a-z-]*' "$tmp/out" | sort -u); do
    grep -qF -- "\`$flag" "$src/docs/cli.md" || bad "docs/cli.md does not document $(basename "$p") $flag"
  done
done
grep -q "GTGEN_COORDINATOR" "$tmp/top" || bad "gtgen --help does not name GTGEN_COORDINATOR"
grep -q "GTGEN_TOKEN_FILE" "$tmp/top" || bad "gtgen --help does not name GTGEN_TOKEN_FILE"

# Defaults and units in the help.
"$gtgen" local --help >"$tmp/local_help"
for part in "--delta-h FT" "(default: 0.05)" "--delta-gamma RAD" "(default: 1e-07)" \
            "--rtol R" "(default: 1e-11)" "--grid N" "--final-time S"; do
  grep -qF -- "$part" "$tmp/local_help" || bad "gtgen local --help lacks '$part'"
done
"$gtgen" jobs --help >"$tmp/jobs_help"
for part in "GTGEN_COORDINATOR" "GTGEN_TOKEN_FILE" "--timeout S" "Exit status"; do
  grep -qF -- "$part" "$tmp/jobs_help" || bad "gtgen jobs --help lacks '$part'"
done
"$worker" --help | grep -qF "GTGEN_COORDINATOR" || bad "gtgen-worker --help lacks GTGEN_COORDINATOR"

# --version.
for p in "$gtgen" "$coordinator" "$worker"; do
  out=$(timeout 20 "$p" --version 2>"$tmp/err")
  rc=$?
  name=$(basename "$p")
  if [ "$rc" -ne 0 ] || ! printf '%s' "$out" | grep -qE "^$name [0-9]+\.[0-9]+\.[0-9]+ \(git [^)]+\)$"; then
    bad "$name --version: exit $rc, '$out' $(cat "$tmp/err")"
  else
    ok
  fi
done

# Unknown flags and stray arguments: exit 2, named.
expect 2 "unknown flag --bogus" "$gtgen" local --bogus 1
expect 2 "unknown flag --bogus" "$gtgen" jobs --bogus
expect 2 "unexpected argument 'extra'" "$gtgen" local extra
expect 2 "unexpected argument '2'" "$gtgen" status 1 2
expect 2 "unexpected argument 'extra'" "$gtgen" submit --aircraft f4 extra
expect 2 "unknown command 'frobnicate'" "$gtgen" frobnicate
expect 2 "unknown flag --bogus" "$coordinator" --db "$tmp/x.db" --bogus
expect 2 "unexpected argument 'extra'" "$coordinator" --db "$tmp/x.db" extra
expect 2 "unknown flag --batches" "$worker" --batches 4
expect 2 "unexpected argument 'extra'" "$worker" extra
expect 2 "--grid" "$gtgen" local --grid abc
expect 2 "--grid" "$gtgen" submit --grid abc --coordinator 127.0.0.1:1
expect 2 "JOB" "$gtgen" status
expect 2 "--db" "$coordinator"
# Bad input found by the core before any solve: 2 as well.
expect 2 "grid_points" "$gtgen" local --grid 1
# `gtgen submit` alone does not start a job.
expect 2 "--aircraft" "$gtgen" submit --coordinator 127.0.0.1:1
# 3: a file named by a flag that does not exist.
expect 3 "no-such" "$gtgen" simulate --table "$tmp/no-such.json"
expect 3 "no-such" "$gtgen" local --aircraft "$tmp/no-such/aircraft.json"

# 4: nothing listening; within 5 s; the hint names the address and
# GTGEN_COORDINATOR.
start=$(date +%s%N)
GTGEN_COORDINATOR=127.0.0.1:1 timeout 30 "$gtgen" jobs >"$tmp/out" 2>"$tmp/err"
rc=$?
ms=$((($(date +%s%N) - start) / 1000000))
echo "gtgen jobs, nothing listening: exit $rc after $ms ms"
if [ "$rc" -ne 4 ] || [ "$ms" -ge 5000 ]; then
  bad "gtgen jobs unreachable: exit $rc after $ms ms: $(cat "$tmp/err")"
elif ! grep -qF "127.0.0.1:1" "$tmp/err" || ! grep -qF "GTGEN_COORDINATOR" "$tmp/err" ||
     ! grep -qF "gtgen-coordinator" "$tmp/err"; then
  bad "gtgen jobs unreachable: no hint: $(cat "$tmp/err")"
else
  ok
fi
expect 4 "UNAVAILABLE" "$gtgen" status 1 --coordinator 127.0.0.1:1
expect 4 "UNAVAILABLE" "$gtgen" submit --aircraft f4 --grid 4 --coordinator 127.0.0.1:1

# 1 and 5 against a running coordinator that requires a token: a second
# coordinator on its address cannot start (1); a call without the token is
# refused (5).
printf 'conventions-test-token\n' >"$tmp/token"
chmod 600 "$tmp/token"
"$coordinator" --db "$tmp/a.db" --listen 127.0.0.1:0 --port-file "$tmp/port" \
  --token-file "$tmp/token" 2>"$tmp/coordinator.log" &
coordinator_pid=$!
for _ in $(seq 100); do
  [ -s "$tmp/port" ] && break
  sleep 0.1
done
port=$(cat "$tmp/port" 2>/dev/null)
if [ -z "$port" ]; then
  bad "the coordinator did not start: $(cat "$tmp/coordinator.log")"
else
  timeout 30 "$coordinator" --db "$tmp/b.db" --listen "127.0.0.1:$port" >/dev/null 2>"$tmp/err"
  rc=$?
  if [ "$rc" -eq 1 ]; then ok; else
    bad "a second coordinator on 127.0.0.1:$port: exit $rc, expected 1: $(head -n 3 "$tmp/err")"
  fi
  expect 5 "UNAUTHENTICATED" "$gtgen" jobs --coordinator "127.0.0.1:$port"
fi
kill "$coordinator_pid" 2>/dev/null
wait "$coordinator_pid" 2>/dev/null

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
