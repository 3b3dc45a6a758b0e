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
  --telemetry "$out/session.csv" >"$out/session.out" 2>&1 &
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

# The sequence of states: after the engagement the recording may drop both hands now and
# then (a clap, the loop's wrap: Teleop -> Stopping -> Standby -> Teleop again), so those
# cycles may repeat; the controlled stop is the one after the switch was released.
check "the states in order, the controlled stop after the enabling switch" $py python3 - "$out/session-events.csv" <<'EOF'
import csv, re, sys
rows = list(csv.DictReader(open(sys.argv[1])))
states = [f"{r['limit']}>{r['value']}" for r in rows if r["kind"] == "state_change"]
seq = " ".join(states)
cycle = "Teleop>Stopping Stopping>Standby Standby>Teleop "
want = (r"^ServoOff>Standby Standby>Teleop (" + cycle + r")*"
        r"(Teleop>Stopping )?(Stopping>Standby )?Standby>Fault Fault>ServoOff ServoOff>Standby "
        r"Standby>ServoOff$")
if not re.match(want, seq):
    sys.exit(f"state sequence: {seq}")
# The switch released in Teleop stops it; in every case nothing engages after it.
released = [float(r["t_s"]) for r in rows if r["kind"] == "safety_input" and r["value"] == "enable_released"]
changes = [(float(r["t_s"]), r["value"]) for r in rows if r["kind"] == "state_change"]
if len(released) != 1:
    sys.exit(f"enable_released events: {released}")
before = [v for t, v in changes if t <= released[0]]
after = [v for t, v in changes if t > released[0]]
if "Teleop" in after:
    sys.exit(f"engaged with the switch released: {after}")
if before[-1] == "Teleop" and after[:2] != ["Stopping", "Standby"]:
    sys.exit(f"the switch released in Teleop, then {after}")
grips = [(r["arm"], r["value"], r["limit"]) for r in rows if r["kind"] == "grip"]
if grips[:3] != [("left", "closed", "command"), ("right", "closed", "command"), ("left", "open", "command")]:
    sys.exit(f"grip events: {grips}")
faults = [r["value"] for r in rows if r["kind"] == "fault"]
if faults != ["estop_input"]:
    sys.exit(f"faults: {faults}")
EOF

# The CiA 402 and 401 traffic, in order, from the candump log "(t) canN ID#DATA".
check "CiA 402 / 401 traffic in the candump log" $py python3 - "$log" <<'EOF'
import re, sys
frames = []
for line in open(sys.argv[1]):
    m = re.match(r"\((\d+\.\d+)\) (can\d) ([0-9A-F]{3})#([0-9A-F]*)$", line.strip())
    if not m:
        sys.exit(f"not a candump -L line: {line!r}")
    frames.append((m[2], int(m[3], 16), bytes.fromhex(m[4])))
def series(bus, cob, value):
    out = []
    for b, c, d in frames:
        if b == bus and c == cob:
            v = value(d)
            if not out or out[-1] != v:
                out.append(v)
    return out
def in_order(seq, want):
    it = iter(seq)
    return all(any(x == w for x in it) for w in want)
problems = []
cw = lambda d: d[0] | d[1] << 8
for bus in ("can0", "can1"):
    for node in range(1, 7):
        rpdo = series(bus, 0x200 + node, cw)
        # enable (0x0F), the e-stop's quick stop (0x02) then disable voltage (0x00) at
        # standstill, enabled again after the reset (no drive faulted: no fault reset),
        # then the normal disable (0x07 -> 0x06).
        want = [0x06, 0x07, 0x0F, 0x02, 0x00, 0x06, 0x07, 0x0F, 0x07, 0x06]
        if not in_order(rpdo, want):
            problems.append(f"{bus} node {node} controlwords {[hex(x) for x in rpdo]}")
        sw = series(bus, 0x180 + node, lambda d: (d[0] | d[1] << 8) & 0x6F)
        # operation enabled (0x27), quick stop active (0x07), switch on disabled (0x40),
        # operation enabled again.
        if not in_order(sw, [0x27, 0x07, 0x40, 0x27]):
            problems.append(f"{bus} node {node} statuswords {[hex(x) for x in sw]}")
# The I/O node (id 20): its inputs (TPDO1 0x194): healthy 0x17, the switch released 0x13,
# the e-stop pressed too 0x10, released 0x13; its outputs (RPDO1 0x214): teleop lamps with
# both valves 0x1B, the left valve open 0x13, the fault lamp with the right valve 0x14.
inputs = series("can0", 0x194, lambda d: d[0])
if not in_order(inputs, [0x17, 0x13, 0x10, 0x13]):
    problems.append(f"I/O node inputs {[hex(x) for x in inputs]}")
outputs = series("can0", 0x214, lambda d: d[0])
if not in_order(outputs, [0x01, 0x03, 0x1B, 0x13, 0x11, 0x14, 0x10, 0x11, 0x10]):
    problems.append(f"I/O node outputs {[hex(x) for x in outputs]}")
if problems:
    sys.exit("\n".join(problems))
print(f"{len(frames)} frames checked")
EOF
exit $fail
