#!/usr/bin/env bash
# Writes the man page (roff, section 1) of a gtgen program from the program's
# own --help and --version output, at build time, so that the page cannot
# drift from the program:
#   gtgen(1):             `gtgen --help` (commands, environment, exit status)
#                         and `gtgen COMMAND --help` of every command it lists;
#   gtgen-coordinator(1), gtgen-worker(1): their --help.
# The help layout read is common/cli.cc's (a description line, "Usage:",
# headings "Name:", entries "  --flag TYPE   description", long ones wrapped
# to an indented next line, "Exit status: ..." last).
# Usage: man_page.sh PROGRAM_BINARY NAME OUT_FILE
set -euo pipefail
bin=$1
name=$2
out=$3

# One --help text on stdin to roff on stdout. mode=program: a whole page's
# sections; part=head (NAME .. COMMANDS/OPTIONS) or part=tail (ENVIRONMENT,
# EXIT STATUS). mode=command: one command's subsection of gtgen(1) (its
# environment and exit status are gtgen's, given once in the tail).
read -r -d '' render <<'AWK' || true
function esc(s) {
  gsub(/\\/, "\\e", s)
  if (s ~ /^[.']/) s = "\\&" s
  return s
}
function trim(s) { sub(/^ +/, "", s); sub(/ +$/, "", s); return s }
# "--aircraft f4|PATH", "-h,--help", "JOB ID", "local": names bold, the
# value placeholder (its unit) italic.
function key_roff(k,   sp, names, type, n, parts, i, p, t, r) {
  sp = index(k, " ")
  if (sp > 0) { names = substr(k, 1, sp - 1); type = substr(k, sp + 1) } else { names = k; type = "" }
  n = split(names, parts, ",")
  r = ""
  for (i = 1; i <= n; i++) {
    p = esc(parts[i]); gsub(/-/, "\\-", p)
    r = r (i > 1 ? ", " : "") "\\fB" p "\\fR"
  }
  if (type != "") { t = esc(type); gsub(/-/, "\\-", t); r = r " \\fI" t "\\fR" }
  return r
}
function emit(s) { if (!skipping) printf "%s\n", s }
function flush_entry() {
  if (entry_key != "") emit(".TP\n" key_roff(entry_key) "\n" esc(trim(entry_desc)))
  entry_key = ""; entry_desc = ""
}
function heading(h) {
  flush_entry()
  if (h == "Environment") {
    section = "env"
    skipping = (mode == "command" || part == "head")
    emit(".SH ENVIRONMENT")
    return
  }
  skipping = (mode == "program" && part == "tail")
  section = (h == "Positionals") ? "opts" : ""
  if (mode == "command") { emit(".PP\n\\fI" esc(h) ":\\fR"); return }
  if (h ~ /commands/) {
    if (!commands_seen) emit(".SH COMMANDS")
    commands_seen = 1
    emit(".SS \"" esc(h) "\"")
  } else if (h == "Options") {
    emit(".SH OPTIONS")
  } else if (h == "Positionals") {
    emit(".SH ARGUMENTS")
  } else {
    emit(".SS \"" esc(h) "\"")
  }
}
function exit_status(text,   n, parts, i, item) {
  skipping = (mode == "command" || part == "head")
  emit(".SH \"EXIT STATUS\"")
  # "0 success; 1 the operation failed (...); ... 5 not permitted. See docs/cli.md."
  n = split(text, parts, /; /)
  item = ""
  for (i = 1; i <= n; i++) {
    if (parts[i] ~ /^[0-9] / && item != "") { exit_item(item); item = "" }
    item = item (item == "" ? "" : "; ") parts[i]
  }
  if (item != "") exit_item(item)
}
function exit_item(s,   tail) {
  tail = ""
  if (match(s, /\. [A-Z].*$/)) { tail = substr(s, RSTART + 2); s = substr(s, 1, RSTART - 1) }
  emit(".TP\n\\fB" substr(s, 1, 1) "\\fR\n" esc(substr(s, 3)))
  if (tail != "") emit(".PP\n" esc(tail))
}
BEGIN { skipping = 0; section = ""; in_exit = 0 }
NR == 1 {
  description = $0
  if (mode == "command") {
    emit(".SS \"" esc(title) "\"\n" esc(description))
  } else {
    skipping = (part == "tail")
    d = description
    # "gtgen 0.1.0 (git ...): what it is" -> "what it is"
    if (index(d, title " ") == 1 && index(d, ": ") > 0) d = substr(d, index(d, ": ") + 2)
    emit(".SH NAME\n" title " \\- " esc(d))
  }
  next
}
/^Usage: / {
  line = substr($0, 8)
  n = split(line, usage, /   +/)
  if (mode == "command") {
    emit(".PP\n\\fBUsage:\\fR " esc(trim(usage[1])))
  } else {
    emit(".SH SYNOPSIS")
    for (i = 1; i <= n; i++) emit((i > 1 ? ".br\n" : "") esc(trim(usage[i])))
  }
  in_usage = 1
  next
}
in_usage && /^       [^ ]/ {  # a further usage line of gtgen's own help
  if (mode == "program") emit(".br\n" esc(trim($0)))
  next
}
{ in_usage = 0 }
/^Exit status:/ { flush_entry(); in_exit = 1; exit_text = substr($0, 14); next }
in_exit && NF > 0 { exit_text = exit_text " " trim($0); next }
in_exit { in_exit = 0; exit_status(trim(exit_text)); next }
/^[A-Z][^:]*:$/ { heading(substr($0, 1, length($0) - 1)); next }
/^                    +[^ ]/ {  # the wrapped description of a long entry
  entry_desc = entry_desc " " trim($0)
  next
}
/^  [^ ]/ {
  flush_entry()
  # An option or argument whose name fills its column (27 characters) is
  # followed by one space only: its description starts in column 29.
  if ((section == "opts" || $0 ~ /^  -/) && substr($0, 28, 1) == " " && substr($0, 29, 1) != " " &&
      length($0) > 28) {
    entry_key = trim(substr($0, 1, 27)); entry_desc = substr($0, 29)
    next
  }
  s = trim($0)
  i = index(s, "  ")
  if (i > 0) { entry_key = substr(s, 1, i - 1); entry_desc = trim(substr(s, i)) } else { entry_key = s; entry_desc = "" }
  next
}
NF == 0 { flush_entry(); next }
{ flush_entry(); emit(".PP\n" esc($0)) }
END {
  flush_entry()
  if (in_exit) exit_status(trim(exit_text))
}
AWK

to_roff() { awk -v mode="$1" -v part="$2" -v title="$3" "$render"; }

version=$("$bin" --version)
version=${version#"$name "}
date=$(date -u -d "@${SOURCE_DATE_EPOCH:-$(date +%s)}" +%Y-%m-%d)
upper=$(printf '%s' "$name" | tr '[:lower:]-' '[:upper:]-')
help=$("$bin" --help)
tmp="$out.tmp"
{
  printf '.\\" Generated by cmake/man_page.sh from `%s --help`; do not edit.\n' "$name"
  printf '.TH %s 1 "%s" "%s %s" "gtgen manual"\n' "$upper" "$date" "$name" "$version"
  printf '.nh\n.ad l\n'
  printf '%s\n' "$help" | to_roff program head "$name"
  if [ "$name" = gtgen ]; then
    printf '.SH "OPTIONS OF EACH COMMAND"\n'
    printf '\\fBgtgen \\fICOMMAND\\fB \\-\\-help\\fR prints the same.\n'
    # The commands `gtgen --help` lists: "  NAME   summary" under a "... commands ...:" heading.
    commands=$(printf '%s\n' "$help" | awk '/commands.*:$/ { on = 1; next } /^$/ { on = 0 }
                                            on && /^  [a-z]/ { print $1 }')
    [ -n "$commands" ] || { echo "man_page.sh: no commands in gtgen --help" >&2; exit 1; }
    for c in $commands; do
      "$bin" "$c" --help | to_roff command body "gtgen $c"
    done
  fi
  printf '%s\n' "$help" | to_roff program tail "$name"
  printf '.SH "SEE ALSO"\n'
  for other in gtgen gtgen-coordinator gtgen-worker; do
    [ "$other" = "$name" ] || printf '\\fB%s\\fR(1), ' "$other"
  done
  printf '\\fIshare/doc/gtgen/cli.md\\fR (every command, flag, default and unit, with examples)\n'
} >"$tmp"
mv "$tmp" "$out"
