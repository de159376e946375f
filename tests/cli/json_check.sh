# Sourced by the CLI tests: check DESCRIPTION JQ_EXPRESSION tests the JSON in
# "$tmp/out.json" (jq -e exits non-zero unless the expression is true), prints
# ok/FAIL and sets fail=1 on failure.
fail=0
check() {
  if jq -e "$2" "$tmp/out.json" >/dev/null; then
    echo "ok: $1"
  else
    echo "FAIL: $1 ($2)"
    fail=1
  fi
}
