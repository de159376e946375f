#!/usr/bin/env bash
# The man pages (issue 20): `cmake --install` puts gtgen.1, gtgen-coordinator.1
# and gtgen-worker.1 into share/man/man1; each renders with `man -l` (and
# groff finds nothing to warn about); gtgen(1) has a subsection "gtgen CMD"
# for every command `gtgen --help` lists, and every page (every command's
# subsection in gtgen(1)) names every flag the program's (command's) --help
# shows, the environment variables it reads and the exit codes.
# Usage: man_page_test.sh BUILD_DIR
set -u
build=$1
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
fail=0
bad() { fail=1; echo "FAIL: $*"; }
if ! cmake --install "$build" --prefix "$prefix" >"$prefix/install.log" 2>&1; then
  cat "$prefix/install.log"
  echo "FAIL: cmake --install"
  exit 1
fi
man1="$prefix/share/man/man1"
gtgen="$prefix/bin/gtgen"

# The page as text, wide enough that no flag is wrapped (man -l writes plain
# text into a pipe; nroff's bold and underline overstrikes are removed).
render() {
  if command -v man >/dev/null; then
    MANWIDTH=200 man -l -P cat "$1" 2>"$prefix/man.err"
  else
    nroff -man -rLL=200n "$1" 2>"$prefix/man.err" | sed 's/.\x08//g'
  fi
}
# The flags a --help text shows ("--name" words at the start of its entries).
flags_of() { grep -oE '^  (-h,)?--[a-z0-9-]+' | sed 's/^ *\(-h,\)\?//' | sort -u; }

for p in gtgen gtgen-coordinator gtgen-worker; do
  page="$man1/$p.1"
  [ -s "$page" ] || { bad "share/man/man1/$p.1 not installed"; continue; }
  render "$page" >"$prefix/$p.txt" || bad "$p.1 does not render"
  [ -s "$prefix/man.err" ] && bad "$p.1: the renderer complained: $(cat "$prefix/man.err")"
  if command -v groff >/dev/null; then
    warnings=$(groff -man -ww -z "$page" 2>&1)
    [ -z "$warnings" ] || bad "$p.1: groff warns: $warnings"
  fi
  sections=(NAME SYNOPSIS "EXIT STATUS" "SEE ALSO")
  # ENVIRONMENT where the program reads variables (gtgen-coordinator reads none).
  "$prefix/bin/$p" --help | grep -q "^Environment:" && sections+=(ENVIRONMENT)
  for s in "${sections[@]}"; do
    grep -q "^$s" "$prefix/$p.txt" || bad "$p.1 has no $s section"
  done
  grep -qE "^ +5 +not authenticated or not permitted" "$prefix/$p.txt" ||
    bad "$p.1: exit status 5 not listed"
  for v in $("$prefix/bin/$p" --help | sed -n 's/^  \(GTGEN_[A-Z_]*\) .*/\1/p'); do
    grep -q "^ *$v" "$prefix/$p.txt" || bad "$p.1: $v not described"
  done
  grep -q "$("$prefix/bin/$p" --version | sed "s/^$p //")" "$prefix/$p.txt" ||
    bad "$p.1 does not carry the program's version"
  if [ "$p" != gtgen ]; then
    for f in $("$prefix/bin/$p" --help | flags_of); do
      grep -qe "$f" "$prefix/$p.txt" || bad "$p.1 does not name $f"
    done
  fi
done

# gtgen(1): every command gtgen --help lists, with all of its flags in its own subsection.
commands=$("$gtgen" --help | sed -n 's/^  \([a-z][a-z-]*\)  .*/\1/p')
n=$(echo "$commands" | wc -w)
[ "$n" -ge 15 ] || bad "gtgen --help lists $n commands (expected at least 15)"
for c in $commands; do
  # The subsection: from its heading "   gtgen CMD" to the next heading.
  awk -v h="   gtgen $c" '$0 == h { on = 1; next } on && /^   [^ ]/ { exit } on' \
    "$prefix/gtgen.txt" >"$prefix/section.txt"
  [ -s "$prefix/section.txt" ] || { bad "gtgen.1 has no subsection for 'gtgen $c'"; continue; }
  grep -q "^ *[a-z].*" "$prefix/section.txt" || bad "gtgen.1, gtgen $c: no description"
  for f in $("$gtgen" "$c" --help | flags_of); do
    grep -qe "$f" "$prefix/section.txt" || bad "gtgen.1, gtgen $c: $f not named"
  done
done
[ "$fail" -eq 0 ] && echo "man pages: 3 installed and rendered; gtgen(1) has all $n commands and their flags"
exit $fail
