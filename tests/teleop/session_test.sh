#!/usr/bin/env bash
# A whole operator's session (issue 10), scripted, on the virtual CANopen bus: 12 fake CiA
# 402 drives and the fake CiA 401 safety I/O node in-process, the bundled two-hand
# recording as the hands (looping), everything through c3-ctl as an operator would:
#   both arms start far from home -> servo-on -> move-home -> the hands engage (Teleop)
#   -> grip close both, grip open left -> the enabling switch released (controlled stop)
#   -> e-stop button (Fault) -> released, reset -> servo-on -> servo-off
# It asserts the sequence of states (events CSV) and the CiA 402 / 401 traffic in the
# candump log the master writes (controlwords and statuswords of the drives, the node's
# inputs and its outputs: lamps and valves).
# A 1 ms RT period and a wide slip budget: this test is about the session, not the host
# (docs/realtime.md); the code path is the 100 us one.
# Usage: session_test.sh BIN_DIR SOURCE_DIR [OUT_DIR]   (OUT_DIR keeps the logs)
set -uo pipefail
bin=$1
src=$2
tmp=$(mktemp -d)
out=${3:-$tmp}
mkdir -p "$out"
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$tmp"' EXIT
fail=0
check() {  # check NAME CONDITION...
  local name=$1
  shift
  if "$@"; then echo "ok   $name"; else echo "FAIL $name"; fail=1; fi
}
step() {  # step NAME CONDITION...: as check, but the session cannot go on without it
  check "$@"
  if [ $fail -ne 0 ]; then
    echo "the session stops here; c3-teleop said:"
    tail -20 "$out/session.out"
    exit 1
  fi
}
py=/usr/bin/env
rec="$src/data/three-claps.v6.jsonl.gz"
log="$out/session.candump.log"
sock="$tmp/session.sock"
rm -f "$log"
rm -rf "$out/record"  # --record needs a new folder (ADR 0108); the last run's is ours
cat >"$tmp/session.toml" <<EOF
[rt]
period_ms = 1.0
slip_max_consecutive = 1000
slip_max_per_second = 100000
feedback_timeout_ms = 200.0
[bus]
exchange_period_ticks = 3
[canopen]
heartbeat_timeout_ms = 500
tpdo_miss_limit = 10
log = "$log"
[sim]
start_left_deg = [30.0, 15.0, -20.0, 40.0, 50.0, -30.0]
start_right_deg = [30.0, 15.0, -20.0, 40.0, 50.0, -30.0]
[safety_io]
enabled = true
[gripper]
enabled = true
[input.replay]
loop = true
EOF
"$bin/c3-teleop" --config "$tmp/session.toml" --bus canopen --canopen-transport virtual \
  --input "replay:$rec" --control-socket "$sock" --duration 240 \
  --record "$out/record" >"$out/session.out" 2>&1 &
pid=$!
ctl() { "$bin/c3-ctl" --socket "$sock" --timeout-ms 10000 "$@"; }
st() {  # st EXPR: a Python expression over the status (s)
  ctl status 2>/dev/null | $py python3 -c "import json,sys; s=json.load(sys.stdin); print($1)" 2>/dev/null
}
wait_for() {  # wait_for EXPR VALUE SECONDS
  local n=$(($3 * 20))
  for _ in $(seq "$n"); do [ "$(st "$1")" = "$2" ] && return 0; sleep 0.05; done
  return 1
}
ok() {  # ok NAME COMMAND...: the command is accepted (exit 0)
  local name=$1
  shift
  ctl "$@" >"$tmp/reply.json" 2>&1
  local rc=$?
  [ $rc -eq 0 ] || cat "$tmp/reply.json"
  step "$name: exit 0 (got $rc)" test $rc -eq 0
}

for _ in $(seq 200); do [ -S "$sock" ] && break; sleep 0.05; done
step "ServoOff at start, the I/O node healthy" wait_for 's["state"], s["io"]["motion_permitted"]' "ServoOff True" 20
ok "servo-on" servo-on
step "Standby" wait_for 's["state"]' Standby 20
# The hands come and go over the tracker all along, but an arm this far from its safe box
# cannot engage: nothing moves until it is home.
sleep 1
check "far from home the hands engage no arm" test "$(st 's["state"], s["arms"]["left"]["following"], s["arms"]["right"]["following"]')" = "Standby False False"
ok "move-home both" move-home both
step "both arms home" wait_for 's["homes"]["done"]' 2 60
step "the hands engage: Teleop" wait_for 's["state"]' Teleop 60
l0=$(st 's["arms"]["left"]["q_cmd_deg"]')
sleep 2
l1=$(st 's["arms"]["left"]["q_cmd_deg"]')
check "teleoperating: the left arm follows its hand ($l0 -> $l1)" test "$l0" != "$l1"
ok "grip close both" grip close both
check "both grippers closed" test "$(st 's["arms"]["left"]["gripper"]["command"], s["arms"]["right"]["gripper"]["command"]')" = "closed closed"
sleep 0.2
ok "grip open left" grip open left
check "the left gripper open, the right one closed" test "$(st 's["arms"]["left"]["gripper"]["command"], s["arms"]["right"]["gripper"]["command"]')" = "open closed"
sleep 0.2
ok "the enabling switch released" sim-io enable released
step "controlled stop: Standby, no arm following" wait_for 's["state"], s["arms"]["left"]["following"], s["arms"]["right"]["following"]' "Standby False False" 20
sleep 0.5
check "the hands engage nothing while it is released" test "$(st 's["state"]')" = Standby
ok "the e-stop button" sim-io estop pressed
step "Fault estop_input" wait_for 's["state"], s["last_fault"]' "Fault estop_input" 20
check "the right gripper still holds" test "$(st 's["arms"]["right"]["gripper"]["command"]')" = closed
ctl reset >"$tmp/reset.json"
rc=$?
check "reset with the button down refused, exit 2 (got $rc)" test $rc -eq 2
check "... inputs_unhealthy" grep -q '"reason": "inputs_unhealthy"' "$tmp/reset.json"
ok "the e-stop released" sim-io estop released
step "the inputs healthy again" wait_for 's["io"]["estop"]' False 20
ok "reset" reset
step "ServoOff" wait_for 's["state"]' ServoOff 20
ok "servo-on again" servo-on
step "Standby again (the switch still released: nothing engages)" wait_for 's["state"]' Standby 20
ok "servo-off" servo-off
step "ServoOff at the end" wait_for 's["state"]' ServoOff 20
kill -TERM $pid
wait $pid
rc=$?
check "SIGTERM in ServoOff: exit 0 (got $rc)" test $rc -eq 0

# The sequence of states, the grips, the one fault, and the CiA 402 / 401 traffic in order
# (check_session.py says what it expects; the qemu test runs it on its session too).
check "the states, the grips and the CiA 402 / 401 traffic of the session" \
  $py python3 "$src/tests/teleop/check_session.py" "$out/record/telemetry-events.csv" "$log"

# The recorded session's report (--analyse): both arms teleoperated, the plant figures from
# the fake drives' feedback, the fault during the session reported but not its outcome
# (it ended in ServoOff), the grippers' commands counted, and no violation in the audit.
"$bin/c3-teleop" --analyse "$out/record" --no-plots >"$out/analyse.out" 2>&1
rc=$?
check "analyse: the session's report, exit 0 (got $rc)" test $rc -eq 0
check "analyse: report.json of the live session" $py python3 - "$out/record/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
problems = []
def want(cond, what):
    if not cond:
        problems.append(what)
want(r["source"] == "live session" and r["plant"]["measured"], "a live session, plant measured")
want(r["session"]["bus"] == "canopen" and r["session"]["finished"], f"session {r['session']}")
want(r["rt_period_us"] == 1000, "the recorded config (rt.period_ms 1) was used")
want(r["faulted_during_run"] and not r["ended_in_fault"], "faulted during the run, not at its end")
want(r["violations"] and sum(r["violations"].values()) == 0, f"violations {r['violations']}")
for arm in ("left", "right"):
    want(r[arm]["frames_evaluated"] > 20, f"{arm}: {r[arm]['frames_evaluated']} frames evaluated")
    want(r[arm]["plant"]["position_error_mm"]["x"]["n"] > 20, f"{arm}: plant figures")
want(r["grippers"]["left"]["by_command"] == 2 and r["grippers"]["right"]["by_command"] == 1,
     f"grippers {r['grippers']}")
want(r["plan_limits"]["left"]["segments"] > 0, "the plan limits from session.json")
sys.exit("; ".join(problems) if problems else 0)
PY
check "analyse: report.md says it is a session and its plant is measured" grep -q "Plant: the drives' measured feedback" "$out/record/report.md"
exit $fail
