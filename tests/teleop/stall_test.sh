#!/usr/bin/env bash
# A stalled controller faults on its slip budget (issue 15 item 5: a 1.2 s SIGSTOP was
# counted as one slip and did not fault). A live `c3-teleop --bus sim` (1 ms period, the
# budget 200 missed releases in a row) is stopped with SIGSTOP for 1.2 s and continued:
# that is ~1200 missed releases, so it must be in Fault with reason slip_budget.
# A busy host only adds missed releases; if it stalls the process for 200 ms by itself
# before the test's own stop, the test cannot tell and says so (exit 77: skipped).
# Usage: stall_test.sh BIN_DIR SOURCE_DIR [SLIP_MAX_PER_SECOND]
set -uo pipefail
bin=$1
src=$2
per_second=${3:-100000}
tmp=$(mktemp -d)
pid=
cleanup() {
  if [ -n "$pid" ]; then
    kill -CONT "$pid" 2>/dev/null
    kill -TERM "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
rec="$src/data/rollAndPitchWithEntry.v6.jsonl.gz"  # 7 s: still running at the stop
printf '[rt]\nperiod_ms = 1.0\nslip_max_consecutive = 200\nslip_max_per_second = %s\nfeedback_timeout_ms = 200.0\n' \
  "$per_second" >"$tmp/live.toml"
sock="$tmp/c3.sock"
"$bin/c3-teleop" --config "$tmp/live.toml" --bus sim --input "replay:$rec" --servo-on \
  --control-socket "$sock" --duration 60 >"$tmp/out" 2>&1 &
pid=$!
for _ in $(seq 200); do [ -S "$sock" ] && break; sleep 0.05; done
status() { "$bin/c3-ctl" --socket "$sock" --timeout-ms 10000 status 2>/dev/null; }
field() {  # field KEY: top-level key, or timing.KEY ("" when there is no answer)
  status | /usr/bin/env python3 -c '
import json, sys
try:
    s = json.load(sys.stdin)
except ValueError:
    sys.exit(0)
k = sys.argv[1]
print(s[k] if k in s else s.get("timing", {}).get(k, ""))' "$1"
}
alive() { kill -0 "$pid" 2>/dev/null; }
state=
for _ in $(seq 200); do
  alive || break
  state=$(field state)
  case "$state" in Standby | Teleop | Stopping | Fault) break ;; esac
  sleep 0.05
done
echo "before the stop: state $state, slips $(field slips), in the last second $(field slips_last_second)"
if [ "$state" = Fault ]; then
  echo "SKIP: the host stalled the controller for >= 200 ms by itself (last fault $(field last_fault)): too slow to tell"
  exit 77
fi
case "$state" in Standby | Teleop | Stopping) ;; *)
  echo "FAIL: never powered (state '$state')"
  cat "$tmp/out"
  exit 1
  ;;
esac
kill -STOP "$pid"
sleep 1.2
kill -CONT "$pid"
for _ in $(seq 100); do
  alive || break
  state=$(field state)
  [ "$state" = Fault ] && break
  sleep 0.05
done
reason=$(field last_fault)
echo "after a 1.2 s SIGSTOP: state $state, last fault $reason, slips $(field slips)"
fail=0
if [ "$state" = Fault ] && [ "$reason" = slip_budget ]; then
  echo "ok   a 1.2 s stall is a Fault (slip_budget)"
else
  echo "FAIL a 1.2 s stall must be a Fault (slip_budget)"
  fail=1
fi
# c3-ctl status reports the stall's length: at least 1.2 s / 1 ms missed releases (a slow
# host only adds to them).
missed=$(field missed_releases)
if [ -n "$missed" ] && [ "$missed" -ge 1000 ]; then
  echo "ok   status reports $missed missed releases"
else
  echo "FAIL status must report >= 1000 missed releases (got '$missed')"
  fail=1
fi
kill -TERM "$pid" 2>/dev/null
wait "$pid"
pid=
[ $fail -ne 0 ] && cat "$tmp/out"
exit $fail
