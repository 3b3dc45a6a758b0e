#!/usr/bin/env bash
# c3-teleop's configuration and load errors at the command line (issue 15): a missing
# config file is a bad configuration (exit 2) like any other; timing that the chosen bus
# cannot keep is refused at load (exit 2, naming key and line); load errors go to stderr
# (a recording that cannot be loaded, a gzip with trailing data: exit 3), a bad
# ui.allowed_hosts refused like any key, stdout stays
# clean. No live run: nothing here depends on the machine's speed.
# Usage: config_cli_test.sh BIN_DIR SOURCE_DIR
set -uo pipefail
bin=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
check() {  # check NAME CONDITION...
  local name=$1
  shift
  if "$@"; then echo "ok   $name"; else echo "FAIL $name"; fail=1; fi
}
rec="$src/data/three-claps.v6.jsonl.gz"

# A missing config file: exit 2 (was 1, from CLI11's ExistingFile check), the cause on stderr.
"$bin/c3-teleop" --config "$tmp/nope.toml" --print-config >"$tmp/nope.out" 2>"$tmp/nope.err"
rc=$?
check "missing config file: exit 2 (got $rc)" test $rc -eq 2
check "missing config file: named on stderr" grep -q "nope.toml: cannot open the file: No such file" "$tmp/nope.err"
check "missing config file: nothing on stdout" test ! -s "$tmp/nope.out"

# rt.period_ms = 1 alone: the exchange period becomes 25 ms, longer than the 20 ms feedback
# timeout; every servo-on faulted. Refused at load for --bus canopen and sim (one exchange
# period for every bus, ADR 0071), not for mock (no exchange).
printf '# a slower RT task\n[rt]\nperiod_ms = 1.0\n' >"$tmp/p1000.toml"
"$bin/c3-teleop" --config "$tmp/p1000.toml" --bus canopen --canopen-transport virtual \
  --input "replay:$rec" --duration 1 >"$tmp/p.out" 2>"$tmp/p.err"
rc=$?
check "canopen with a 25 ms SYNC: exit 2 (got $rc)" test $rc -eq 2
check "canopen timing: names file, line and key" grep -q "p1000.toml:3: key 'rt.period_ms'" "$tmp/p.err"
check "canopen timing: says what to change" grep -q "bus.exchange_period_ticks" "$tmp/p.err"
check "canopen timing: nothing started" test ! -s "$tmp/p.out"
"$bin/c3-teleop" --config "$tmp/p1000.toml" --bus sim --print-config >/dev/null 2>&1
check "the same file with --bus sim: refused too" test $? -eq 2
"$bin/c3-teleop" --config "$tmp/p1000.toml" --bus mock --print-config >/dev/null 2>&1
check "the same file with --bus mock: accepted" test $? -eq 0
printf '[rt]\nperiod_ms = 1.0\n[bus]\nexchange_period_ticks = 2\n' >"$tmp/p1000ok.toml"
"$bin/c3-teleop" --config "$tmp/p1000ok.toml" --bus canopen --print-config >/dev/null 2>&1
check "1 ms period with a 2 ms SYNC: accepted" test $? -eq 0

# A cross-field error names the real key and the line.
printf '[input.validation]\ngap_interval_ms = 2000.0\n' >"$tmp/cross.toml"
"$bin/c3-teleop" --config "$tmp/cross.toml" --print-config >/dev/null 2>"$tmp/cross.err"
rc=$?
check "cross-field error: exit 2 (got $rc)" test $rc -eq 2
check "cross-field error: real key and line" grep -q "cross.toml:2: key 'input.validation.max_jump_ms'" "$tmp/cross.err"

# ui.allowed_hosts (issue 30): a value that is no host[:port] refuses to start, naming line,
# key and why; a good list is taken.
printf '[ui]\n# a tunnel and a URL by mistake\nallowed_hosts = ["localhost:9000", "http://cell.example/"]\n' \
  >"$tmp/hosts.toml"
"$bin/c3-teleop" --config "$tmp/hosts.toml" --print-config >/dev/null 2>"$tmp/hosts.err"
rc=$?
check "ui.allowed_hosts with a URL: exit 2 (got $rc)" test $rc -eq 2
check "ui.allowed_hosts with a URL: line, key and reason" \
  grep -q "hosts.toml:3: key 'ui.allowed_hosts': 'http://cell.example/' is not host\[:port\]" "$tmp/hosts.err"
printf '[ui]\nallowed_hosts = ["localhost:9000", "cell.example"]\n' >"$tmp/hosts-ok.toml"
"$bin/c3-teleop" --config "$tmp/hosts-ok.toml" --print-config >/dev/null 2>&1
check "ui.allowed_hosts with a tunnel and a proxy's name: accepted" test $? -eq 0

# Load errors of the report go to stderr, exit 3.
"$bin/c3-teleop" --bus sim --input "replay:$tmp/none.v6.jsonl" --report "$tmp/r1" --no-plots \
  >"$tmp/r1.out" 2>"$tmp/r1.err"
rc=$?
check "missing recording: exit 3 (got $rc)" test $rc -eq 3
check "missing recording: error on stderr" grep -q "cannot load .*none.v6.jsonl" "$tmp/r1.err"
check "missing recording: not on stdout" bash -c "! grep -q 'cannot load' '$tmp/r1.out'"
{ cat "$rec"; printf 'trailing junk\n'; } >"$tmp/junk.v6.jsonl.gz"
"$bin/c3-teleop" --bus sim --input "replay:$tmp/junk.v6.jsonl.gz" --report "$tmp/r2" --no-plots \
  >"$tmp/r2.out" 2>"$tmp/r2.err"
rc=$?
check "gzip with trailing data: exit 3 (got $rc)" test $rc -eq 3
check "gzip with trailing data: said on stderr" grep -q "trailing data after the gzip stream" "$tmp/r2.err"

exit $fail
