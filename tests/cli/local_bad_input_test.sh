#!/usr/bin/env bash
# Bad input to `gtgen local`: each case must exit non-zero within seconds
# (validation happens before any solve) and print exactly one line on stderr
# naming the field. Usage: local_bad_input_test.sh GTGEN_BINARY SOURCE_DIR
set -u
gtgen=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0

make_aircraft() {  # name -> folder with a copy of the f4 data
  mkdir -p "$tmp/$1"
  cp "$src"/data/f4/*.csv "$src"/data/f4/aircraft.json "$tmp/$1/"
  echo "$tmp/$1/aircraft.json"
}

check() {  # description, expected text in the message, command...
  local what=$1 expect=$2
  shift 2
  local err
  err=$(timeout 60 "$@" 2>&1 >/dev/null)
  local rc=$?
  local lines
  lines=$(printf '%s\n' "$err" | grep -c .)
  if [ $rc -ne 0 ] && [ $rc -ne 124 ] && [ "$lines" -eq 1 ] && printf '%s' "$err" | grep -q -- "$expect"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: $what (rc=$rc, lines=$lines): $err"
  fi
}

check "missing aircraft file" "no-such" "$gtgen" local --aircraft "$tmp/no-such/aircraft.json"
check "unknown start rule" "start-rule" "$gtgen" local --heading-to-go-deg 0,15 --start-rule energy-turn
a=$(make_aircraft nan)
sed -i '3s/0.013/nan/' "$tmp/nan/cd0.csv"
check "NaN in a table" "cd0.csv" "$gtgen" local --aircraft "$a"
a=$(make_aircraft mach)
sed -i '4s/^0.8,/0.3,/' "$tmp/mach/cd0.csv"
check "non-increasing Mach" "mach" "$gtgen" local --aircraft "$a"
a=$(make_aircraft wing)
sed -i 's/"wing_area_ft2": 530.0/"wing_area_ft2": -530.0/' "$tmp/wing/aircraft.json"
check "negative wing area" "wing_area_ft2" "$gtgen" local --aircraft "$a"
check "grid < 2" "grid_points" "$gtgen" local --aircraft f4 --grid 1
check "table tolerance h = 0" "table_tolerance.h_ft" "$gtgen" local --aircraft f4 --table-tolerance h=0
check "table tolerance unknown quantity" "speed" "$gtgen" local --aircraft f4 --table-tolerance speed=1
check "max grid points < 9" "max_grid_points" "$gtgen" local --aircraft f4 --max-grid-points 3
check "delta h = 0" "delta_h_ft" "$gtgen" local --aircraft f4 --delta-h 0
check "delta h < 0" "delta_h_ft" "$gtgen" local --aircraft f4 --delta-h -0.05
check "final time = 0" "final_time_s" "$gtgen" local --aircraft f4 --final-time 0
check "final time < 0" "final_time_s" "$gtgen" local --aircraft f4 --final-time -10
check "delta gamma = 0" "delta_gamma_rad" "$gtgen" local --aircraft f4 --delta-gamma 0
check "unknown aircraft" "no-such-aircraft" "$gtgen" local --aircraft no-such-aircraft
check "non-numeric grid" "grid" "$gtgen" local --aircraft f4 --grid abc
check "unknown flag" "bogus" "$gtgen" local --bogus 1
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
