#!/usr/bin/env bash
# c3-teleop as a program: exit codes, the bad-config refusal, the bus-load printout, and
# live runs (SimBus and CANopen with in-process fake drives) driven through c3-ctl.
# Live runs use a 1 ms RT period and a wide slip budget: this test must pass on a shared,
# noisy machine, where a 100 us period slips (docs/realtime.md); the code path is the same.
# Usage: cli_test.sh BIN_DIR SOURCE_DIR
set -uo pipefail
bin=$1
src=$2
tmp=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$tmp"' EXIT
fail=0
check() {  # check NAME CONDITION...
  local name=$1
  shift
  if "$@"; then echo "ok   $name"; else echo "FAIL $name"; fail=1; fi
}
rec="$src/data/three-claps.v6.jsonl.gz"
st_of() {  # st_of SOCKET EXPR: a Python expression over that controller's status (s)
  "$bin/c3-ctl" --socket "$1" --timeout-ms 10000 status |
    /usr/bin/env python3 -c "import json,sys; s=json.load(sys.stdin); print($2)"
}

# --- usage and configuration ---------------------------------------------------------
"$bin/c3-teleop" --bus nonsense >/dev/null 2>&1
check "unknown bus: exit 1" test $? -eq 1
printf '[safety]\n# comment\ntcp_speed_max_m_s = -1\n' >"$tmp/bad.toml"
"$bin/c3-teleop" --config "$tmp/bad.toml" --bus sim --input "replay:$rec" 2>"$tmp/bad.err"
check "bad config: exit 2" test $? -eq 2
check "bad config: names file, line and key" grep -q "bad.toml:3: key 'safety.tcp_speed_max_m_s'" "$tmp/bad.err"
printf '[rt]\nperiodus = 100\n' >"$tmp/bad2.toml"
"$bin/c3-teleop" --config "$tmp/bad2.toml" --print-config 2>"$tmp/bad2.err" >/dev/null
check "unknown key: exit 2 and named" grep -q "bad2.toml:2: key 'rt.periodus': unknown key" "$tmp/bad2.err"
"$bin/c3-teleop" --print-config >"$tmp/all.toml"
check "print-config: exit 0" test $? -eq 0
"$bin/c3-teleop" --config "$tmp/all.toml" --print-config >"$tmp/all2.toml"
check "print-config output loads back unchanged" cmp -s <(tail -n +2 "$tmp/all.toml") <(tail -n +2 "$tmp/all2.toml")

"$bin/c3-teleop" --print-config-markdown >"$tmp/config.md"
check "docs/config.md is the current --print-config-markdown" \
  cmp -s "$tmp/config.md" <(sed -n '/^| key | type/,$p' "$src/docs/config.md")

# --- bus load --------------------------------------------------------------------------
"$bin/c3-teleop" --bus canopen --bus-load >"$tmp/load.txt"
check "bus-load: exit 0 with the default topology" test $? -eq 0
check "bus-load: two buses, within 70 %" grep -q "verdict: OK" "$tmp/load.txt"
check "bus-load: per-bus worst case printed" test "$(grep -c 'worst case' "$tmp/load.txt")" -eq 2
printf '[bus]\nexchange_period_ticks = 5\n' >"$tmp/fast.toml"
"$bin/c3-teleop" --config "$tmp/fast.toml" --bus canopen --bus-load >"$tmp/load2.txt"
check "bus-load: over the limit refused (exit 2)" test $? -eq 2

# --- live: SimBus, replay at recorded speed, c3-ctl ------------------------------------
# The slip budget is widened: under a sanitizer on a busy machine a 1 ms loop slips too,
# and this test is about the program, not the machine (the budget has its own tests in
# tests/rt).
printf '[rt]\nperiod_ms = 1.0\nslip_max_consecutive = 1000\nslip_max_per_second = 100000\nfeedback_timeout_ms = 200.0\n[bus]\nexchange_period_ticks = 3\n[canopen]\nheartbeat_timeout_ms = 500\ntpdo_miss_limit = 10\n' >"$tmp/live.toml"
sock="$tmp/c3.sock"
# The replay loops: the commands below must not race the recording's end on a slow host.
{ cat "$tmp/live.toml"; printf '[input.replay]\nloop = true\n'; } >"$tmp/loop.toml"
"$bin/c3-teleop" --config "$tmp/loop.toml" --bus sim --input "replay:$rec" \
  --control-socket "$sock" --duration 120 --telemetry "$tmp/tel.csv" >"$tmp/live.out" 2>&1 &
pid=$!
for _ in $(seq 100); do [ -S "$sock" ] && break; sleep 0.05; done
check "live: control socket is there, mode 0600" test "$(stat -c %a "$sock" 2>/dev/null)" = 600
# A long reply timeout: under a sanitizer on a busy host a reply can take seconds, and this
# test is about what the controller answers, not how fast (the e-stop below has its own).
ctl() { "$bin/c3-ctl" --socket "$sock" --timeout-ms 10000 "$@"; }
state() { ctl status | /usr/bin/env python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])'; }
check "live: starts in ServoOff" test "$(state)" = ServoOff
# One controller per socket (issue 15 item 3): a second instance refuses, exit 3, and the
# first keeps its socket.
"$bin/c3-teleop" --config "$tmp/live.toml" --bus sim --input "replay:$rec" \
  --control-socket "$sock" --duration 5 >"$tmp/second.out" 2>&1
rc=$?
check "second instance on the same socket: exit 3 (got $rc)" test $rc -eq 3
check "second instance: says another controller runs" grep -q "another controller is running" "$tmp/second.out"
check "first instance keeps its socket and answers" test "$(state)" = ServoOff
ctl bogus >"$tmp/bogus.json"
check "live: unknown command refused (exit 1 + error)" grep -q '"ok": false' "$tmp/bogus.json"
ctl servo-on >/dev/null
for _ in $(seq 100); do s=$(state); [ "$s" = Teleop ] && break; sleep 0.05; done
check "live: servo-on then hands -> Teleop" test "$s" = Teleop
ctl move-home >"$tmp/home-teleop.json"
rc=$?
check "live: move-home in Teleop refused, exit 2 (got $rc)" test $rc -eq 2
check "live: move-home in Teleop: reason not_standby" grep -q '"reason": "not_standby"' "$tmp/home-teleop.json"
ctl move-home sideways >"$tmp/home-bad.json"
rc=$?
check "live: move-home with a bad arm refused, exit 2 (got $rc)" test $rc -eq 2
check "live: move-home with a bad arm: says the usage" grep -q 'usage: move-home' "$tmp/home-bad.json"
# The e-stop while hostile local clients hold connections (issue 15 item 1): one sending a
# byte every 0.9 s, 40 silent ones, reconnecting whenever the server closes them. The
# hostile clients outlast c3-ctl's 5 s timeout, so a server that served them first would
# miss it; the reply must come, and the controller must be in Fault.
python3 "$src/tests/teleop/hostile_clients.py" "$sock" --slow 1 --silent 40 --seconds 15 \
  >"$tmp/hostile.out" 2>&1 &
hostile=$!
for _ in $(seq 100); do grep -q '^ready' "$tmp/hostile.out" && break; sleep 0.05; done
sleep 0.3
"$bin/c3-ctl" --socket "$sock" --timeout-ms 5000 estop >"$tmp/estop.json" 2>"$tmp/estop.err"
rc=$?
check "live: estop under 41 hostile clients answered, exit 0 (got $rc: $(cat "$tmp/estop.err"))" test $rc -eq 0
check "live: estop reply is the RT task's acceptance" grep -q '"accepted": "estop"' "$tmp/estop.json"
s=$(state)
check "live: estop -> Fault at once (state $s)" test "$s" = Fault
# Refusals carry the RT task's verdict (issue 15 item 8).
ctl servo-on >"$tmp/on-fault.json"
rc=$?
check "live: servo-on in Fault refused, exit 2 (got $rc)" test $rc -eq 2
check "live: servo-on in Fault: reason in_fault" grep -q '"reason": "in_fault"' "$tmp/on-fault.json"
kill $hostile 2>/dev/null
wait $hostile 2>/dev/null
ctl reset >"$tmp/reset.json"
rc=$?
check "live: reset in Fault accepted, exit 0 (got $rc)" test $rc -eq 0
for _ in $(seq 40); do s=$(state); [ "$s" = ServoOff ] && break; sleep 0.05; done
check "live: reset -> ServoOff" test "$s" = ServoOff
ctl reset >"$tmp/reset2.json"
rc=$?
check "live: reset outside Fault refused, exit 2 (got $rc)" test $rc -eq 2
check "live: reset outside Fault: reason not_in_fault" grep -q '"reason": "not_in_fault"' "$tmp/reset2.json"
ctl servo-on >"$tmp/on.json"
rc=$?
check "live: servo-on in ServoOff accepted, exit 0 (got $rc)" test $rc -eq 0
check "live: servo-on reply says accepted" grep -q '"accepted": "servo-on"' "$tmp/on.json"
sleep 0.5
kill -TERM $pid
wait $pid
rc=$?
check "live: SIGTERM -> controlled stop, exit 0 (got $rc)" test $rc -eq 0
check "live: stopped in ServoOff" grep -q "stopped in ServoOff" "$tmp/live.out"
check "live: telemetry CSV header" grep -q "^t_s,tick,state," "$tmp/tel.csv"
check "live: telemetry rows" test "$(wc -l <"$tmp/tel.csv")" -gt 500
check "live: events log has the estop" grep -q ",estop," "$tmp/tel-events.csv"

check "live: events log has the refused servo-on" grep -q ",command_refused,both,,servo_on," "$tmp/tel-events.csv"

# --- --control-socket at a regular file: refused, the file is left alone -----------------
echo precious >"$tmp/not-a-socket"
"$bin/c3-teleop" --bus sim --input "replay:$rec" --control-socket "$tmp/not-a-socket" \
  --duration 5 >"$tmp/file.out" 2>&1
rc=$?
check "control socket at a regular file: exit 3 (got $rc)" test $rc -eq 3
check "control socket at a regular file: says not a socket" grep -q "not a socket" "$tmp/file.out"
check "control socket at a regular file: file intact" test "$(cat "$tmp/not-a-socket")" = precious

# --- signals: SIGHUP / SIGQUIT stop like SIGTERM, SIGPIPE is ignored (issue 15 item 4) ----
# env --default-signal: a background job of a non-interactive shell starts with SIGINT and
# SIGQUIT ignored; reset them so that the test sees what a terminal or systemd would.
for sig in HUP QUIT; do
  ssock="$tmp/sig-$sig.sock"
  env --default-signal "$bin/c3-teleop" --config "$tmp/live.toml" --bus sim --input "replay:$rec" --servo-on \
    --control-socket "$ssock" --duration 60 --telemetry "$tmp/sig-$sig.csv" \
    >"$tmp/sig-$sig.out" 2>&1 &
  spid=$!
  for _ in $(seq 200); do
    s=$("$bin/c3-ctl" --socket "$ssock" --timeout-ms 10000 status 2>/dev/null |
      /usr/bin/env python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])' 2>/dev/null)
    [ "$s" = Standby ] || [ "$s" = Teleop ] && break
    sleep 0.05
  done
  check "SIG$sig: powered before the signal (state $s)" test "$s" = Standby -o "$s" = Teleop
  kill -$sig $spid
  wait $spid
  rc=$?
  check "SIG$sig: controlled stop, exit 0 (got $rc)" test $rc -eq 0
  check "SIG$sig: said so" grep -q "SIG$sig: controlled stop and servo off" "$tmp/sig-$sig.out"
  check "SIG$sig: stopped in ServoOff, servos off" grep -q "stopped in ServoOff" "$tmp/sig-$sig.out"
  check "SIG$sig: events CSV has the servo-off" grep -q ",command,both,,servo_off," "$tmp/sig-$sig-events.csv"
  check "SIG$sig: events CSV has the ServoOff entry" grep -q ",state_change,both,,ServoOff," "$tmp/sig-$sig-events.csv"
  check "SIG$sig: socket removed" test ! -e "$ssock"
done
# stdout into a pipe whose reader is gone: the writes fail with EPIPE, the run goes on.
"$bin/c3-teleop" --config "$tmp/live.toml" --bus sim --input "replay:$rec" \
  --control-socket "$tmp/pipe.sock" --duration 1 2>"$tmp/pipe.err" | true
rc=${PIPESTATUS[0]}
check "stdout to a closed pipe: no SIGPIPE death, exit 0 (got $rc)" test $rc -eq 0

# --- move-home on every bus (issue 10 item 1): both arms start far from home, no hands ----
# udp input on a port nobody sends to: the arms stay in Standby until they are home.
head -c 32 /dev/urandom >"$tmp/udp.key"
chmod 600 "$tmp/udp.key"
printf '[sim]\nstart_left_deg = [30.0, 15.0, -20.0, 40.0, 50.0, -30.0]\nstart_right_deg = [30.0, 15.0, -20.0, 40.0, 50.0, -30.0]\n[input.udp]\nkey_file = "%s"\n' "$tmp/udp.key" >"$tmp/far.toml"
cat "$tmp/live.toml" "$tmp/far.toml" >"$tmp/home.toml"
for bus in sim canopen; do
  hsock="$tmp/home-$bus.sock"
  transport=()
  [ $bus = canopen ] && transport=(--canopen-transport virtual)
  "$bin/c3-teleop" --config "$tmp/home.toml" --bus $bus "${transport[@]}" \
    --input udp:127.0.0.1:47$((RANDOM % 900 + 100)) --servo-on --control-socket "$hsock" \
    --duration 60 --telemetry "$tmp/home-$bus.csv" >"$tmp/home-$bus.out" 2>&1 &
  hpid=$!
  hctl() { "$bin/c3-ctl" --socket "$hsock" --timeout-ms 10000 "$@"; }
  for _ in $(seq 200); do
    s=$(hctl status 2>/dev/null | /usr/bin/env python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])' 2>/dev/null)
    [ "$s" = Standby ] && break
    sleep 0.05
  done
  check "home $bus: Standby far from home (state $s)" test "$s" = Standby
  hctl move-home both >"$tmp/home-$bus.json"
  rc=$?
  check "home $bus: move-home accepted, exit 0 (got $rc)" test $rc -eq 0
  check "home $bus: reply has the planned duration" grep -q '"duration_s"' "$tmp/home-$bus.json"
  for _ in $(seq 400); do
    hctl status >"$tmp/home-st-$bus.json" 2>/dev/null
    /usr/bin/env python3 -c 'import json,sys; sys.exit(0 if json.load(open(sys.argv[1]))["homes"]["done"] == 2 else 1)' "$tmp/home-st-$bus.json" && break
    sleep 0.05
  done
  check "home $bus: both arms home, the measured joints within 0.1 deg" /usr/bin/env python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))
home = [0.0, 0.0, 0.0, 0.0, 90.0, 0.0]
ok = s["homes"]["done"] == 2 and s["state"] == "Standby"
for arm in ("left", "right"):
    ok = ok and not s["arms"][arm]["homing"]
    ok = ok and all(abs(q - h) < 0.1 for q, h in zip(s["arms"][arm]["q_act_deg"], home))
sys.exit(0 if ok else 1)' "$tmp/home-st-$bus.json"
  # Jog (hold-to-run): the left J1 held for 0.4 s moves, then stops; the right arm stays.
  jq() { st_of "$hsock" "$1"; }
  j1=$(jq 's["arms"]["left"]["q_cmd_deg"][0]')
  r1=$(jq 's["arms"]["right"]["q_cmd_deg"]')
  hctl --hold 0.4 jog left joint 1 0.5 >"$tmp/jog-$bus.json"
  rc=$?
  check "jog $bus: held 0.4 s, every request accepted, exit 0 (got $rc)" test $rc -eq 0
  check "jog $bus: the reply names the arm and frame" grep -q '"frame": "joint"' "$tmp/jog-$bus.json"
  for _ in $(seq 100); do [ "$(jq 's["arms"]["left"]["activity"]')" = holding ] && break; sleep 0.05; done
  j2=$(jq 's["arms"]["left"]["q_cmd_deg"][0]')
  check "jog $bus: left J1 moved ($j1 -> $j2 deg) and stopped" /usr/bin/env python3 -c "import sys; sys.exit(0 if $j2 - $j1 > 2.0 else 1)"
  check "jog $bus: the right arm did not move" test "$(jq 's["arms"]["right"]["q_cmd_deg"]')" = "$r1"
  check "jog $bus: counted" test "$(jq 's["jogs"]')" -ge 1
  # Backwards: a negative speed is the command's argument, not an option (issue 30 item 6).
  hctl --hold 0.4 jog left joint 1 -0.5 >"$tmp/jog-back-$bus.json"
  rc=$?
  check "jog $bus: a negative speed held 0.4 s, exit 0 (got $rc)" test $rc -eq 0
  for _ in $(seq 100); do [ "$(jq 's["arms"]["left"]["activity"]')" = holding ] && break; sleep 0.05; done
  j3=$(jq 's["arms"]["left"]["q_cmd_deg"][0]')
  check "jog $bus: left J1 moved back ($j2 -> $j3 deg)" /usr/bin/env python3 -c "import sys; sys.exit(0 if $j2 - $j3 > 2.0 else 1)"
  hctl jog left joint 1 +-0.5 >"$tmp/jog-plusminus-$bus.json" 2>&1
  rc=$?
  check "jog $bus: '+-0.5' is no speed, exit 2 (got $rc)" test $rc -eq 2
  hctl jog left joint 9 0.5 >"$tmp/jog-bad-$bus.json" 2>&1
  rc=$?
  check "jog $bus: a bad jog line, exit 2 with the usage (got $rc)" test $rc -eq 2
  check "jog $bus: ... usage" grep -q 'usage: jog' "$tmp/jog-bad-$bus.json"
  # Per-arm servo: the left arm off while the right one stays on, then back on.
  hctl servo-off left >"$tmp/off-left-$bus.json"
  rc=$?
  check "servo $bus: servo-off left accepted, exit 0 (got $rc)" test $rc -eq 0
  arm_power() {  # ARM -> "servo power" of that arm
    hctl status | /usr/bin/env python3 -c 'import json,sys; a=json.load(sys.stdin)["arms"][sys.argv[1]]; print(a["servo"], a["power"])' "$1"
  }
  for _ in $(seq 200); do p=$(arm_power left); [ "$p" = "False off" ] && break; sleep 0.05; done
  check "servo $bus: the left arm off ($p)" test "$p" = "False off"
  p=$(arm_power right)
  check "servo $bus: the right arm still on ($p)" test "$p" = "True on"
  hctl jog left joint 1 0.5 >"$tmp/jog-off-$bus.json"
  rc=$?
  check "jog $bus: the arm that is off refused, exit 2 (got $rc)" test $rc -eq 2
  check "jog $bus: ... reason no_arm" grep -q '"reason": "no_arm"' "$tmp/jog-off-$bus.json"
  check "servo $bus: still Standby" test "$(hctl status | /usr/bin/env python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])')" = Standby
  hctl servo-off left >"$tmp/off-left2-$bus.json"
  rc=$?
  check "servo $bus: servo-off left again refused, exit 2 (got $rc)" test $rc -eq 2
  check "servo $bus: ... reason already_off" grep -q '"reason": "already_off"' "$tmp/off-left2-$bus.json"
  hctl servo-on left >"$tmp/on-left-$bus.json"
  rc=$?
  check "servo $bus: servo-on left joins, exit 0 (got $rc)" test $rc -eq 0
  for _ in $(seq 200); do p=$(arm_power left); [ "$p" = "True on" ] && break; sleep 0.05; done
  check "servo $bus: the left arm on again ($p)" test "$p" = "True on"
  kill -TERM $hpid
  wait $hpid
  rc=$?
  check "home $bus: SIGTERM, exit 0 (got $rc)" test $rc -eq 0
  check "home $bus: events CSV has both home_done" test "$(grep -c ',home_done,' "$tmp/home-$bus-events.csv")" -eq 2
done

# --- safety inputs: the simulated node (sim) and the fake CiA 401 node (canopen virtual),
# worked through c3-ctl sim-io; the grippers' valves on the same node (c3-ctl grip) -------
{ cat "$tmp/home.toml"; printf '[safety_io]\nenabled = true\n[gripper]\nenabled = true\n'; } >"$tmp/io.toml"
# The CANopen run also writes its candump log, to show the I/O node's traffic.
sed "s|^\[canopen\]$|[canopen]\nlog = \"$tmp/io-canopen.log\"|" "$tmp/io.toml" >"$tmp/io-canopen.toml"
for bus in sim canopen; do
  isock="$tmp/io-$bus.sock"
  conf="$tmp/io.toml"
  transport=()
  if [ $bus = canopen ]; then conf="$tmp/io-canopen.toml"; transport=(--canopen-transport virtual); fi
  "$bin/c3-teleop" --config "$conf" --bus $bus "${transport[@]}" \
    --input udp:127.0.0.1:47$((RANDOM % 900 + 100)) --servo-on --control-socket "$isock" \
    --duration 60 --telemetry "$tmp/io-$bus.csv" >"$tmp/io-$bus.out" 2>&1 &
  ipid=$!
  ictl() { "$bin/c3-ctl" --socket "$isock" --timeout-ms 10000 "$@"; }
  ist() { st_of "$isock" "$1"; }
  for _ in $(seq 200); do [ "$(ist 's["state"]' 2>/dev/null)" = Standby ] && break; sleep 0.05; done
  check "io $bus: Standby with the node's inputs in the status" test "$(ist 's["io"]["node"], s["io"]["motion_permitted"]')" = "ok True"
  ictl grip close left >"$tmp/io-grip-$bus.json"
  rc=$?
  check "io $bus: grip close left in Standby, exit 0 (got $rc)" test $rc -eq 0
  check "io $bus: ... the status has it closed by command" test "$(ist 's["arms"]["left"]["gripper"]["command"], s["arms"]["left"]["gripper"]["source"], s["arms"]["right"]["gripper"]["command"]')" = "closed command open"
  ictl grip sideways >"$tmp/io-grip-bad-$bus.json"
  rc=$?
  check "io $bus: a bad grip line refused, exit 2 (got $rc)" test $rc -eq 2
  check "io $bus: ... with its usage" grep -q 'usage: grip open|close' "$tmp/io-grip-bad-$bus.json"
  ictl sim-io enable released >/dev/null
  rc=$?
  check "io $bus: sim-io enable released, exit 0 (got $rc)" test $rc -eq 0
  for _ in $(seq 100); do [ "$(ist 's["io"]["enabled"]')" = False ] && break; sleep 0.02; done
  ictl jog left joint 1 0.5 >"$tmp/io-jog-$bus.json"
  rc=$?
  check "io $bus: a jog with the enabling switch released refused, exit 2 (got $rc)" test $rc -eq 2
  check "io $bus: ... reason not_enabled" grep -q '"reason": "not_enabled"' "$tmp/io-jog-$bus.json"
  ictl grip open left >"$tmp/io-grip-ne-$bus.json"
  rc=$?
  check "io $bus: grip with the enabling switch released refused, exit 2 (got $rc)" test $rc -eq 2
  check "io $bus: ... reason not_enabled" grep -q '"reason": "not_enabled"' "$tmp/io-grip-ne-$bus.json"
  ictl sim-io enable held estop pressed >/dev/null
  for _ in $(seq 100); do [ "$(ist 's["state"]')" = Fault ] && break; sleep 0.02; done
  check "io $bus: the e-stop button: Fault (estop_input)" test "$(ist 's["state"], s["last_fault"]')" = "Fault estop_input"
  ictl grip open left >"$tmp/io-grip-f-$bus.json"
  rc=$?
  check "io $bus: grip in Fault refused, exit 2 (got $rc)" test $rc -eq 2
  check "io $bus: ... reason in_fault, and the gripper still holds" test "$(grep -c '"reason": "in_fault"' "$tmp/io-grip-f-$bus.json") $(ist 's["arms"]["left"]["gripper"]["command"]')" = "1 closed"
  ictl reset >"$tmp/io-reset-$bus.json"
  rc=$?
  check "io $bus: reset while the button is down refused, exit 2 (got $rc)" test $rc -eq 2
  check "io $bus: ... reason inputs_unhealthy" grep -q '"reason": "inputs_unhealthy"' "$tmp/io-reset-$bus.json"
  ictl sim-io estop released >/dev/null
  for _ in $(seq 100); do [ "$(ist 's["io"]["estop"]')" = False ] && break; sleep 0.02; done
  ictl sim-io reset down >/dev/null
  for _ in $(seq 100); do [ "$(ist 's["state"]')" = ServoOff ] && break; sleep 0.02; done
  ictl sim-io reset up >/dev/null
  check "io $bus: released, then the reset button: ServoOff" test "$(ist 's["state"]')" = ServoOff
  ictl sim-io door ajar >"$tmp/io-bad-$bus.json" 2>&1
  rc=$?
  check "io $bus: a bad sim-io line refused, exit 2 (got $rc)" test $rc -eq 2
  check "io $bus: ... with the states it takes" grep -q 'closed or open' "$tmp/io-bad-$bus.json"
  ictl sim-io node lost >/dev/null
  for _ in $(seq 200); do [ "$(ist 's["state"]')" = Fault ] && break; sleep 0.02; done
  check "io $bus: the node goes silent: Fault (safety_io_lost)" test "$(ist 's["state"], s["last_fault"]')" = "Fault safety_io_lost"
  kill -TERM $ipid
  wait $ipid
  rc=$?
  check "io $bus: SIGTERM in Fault, exit 4 (got $rc)" test $rc -eq 4
  check "io $bus: the events CSV has the button's changes" grep -q ',safety_input,both,,estop_pressed,' "$tmp/io-$bus-events.csv"
  check "io $bus: ... and the refused-then-accepted reset button" grep -q ',reset_pressed,accepted' "$tmp/io-$bus-events.csv"
  check "io $bus: ... and the grip" grep -q ',grip,left,,closed,command' "$tmp/io-$bus-events.csv"
done
# The simulated grippers' jaws are measured: the telemetry's left_grip_measured reached 1.
check "io sim: the telemetry has the left jaws closed" /usr/bin/env python3 -c "
import csv,sys
rows=list(csv.DictReader(open('$tmp/io-sim.csv')))
sys.exit(0 if any(r['left_grip_closed']=='1' and float(r['left_grip_measured'])==1.0 for r in rows) else 1)"
# candump -L lines "(t) can0 ID#DATA": the I/O node's TPDO1 (0x194, its inputs) and RPDO1
# (0x214, the lamps) were on the bus.
check "io canopen: the candump log has the node's inputs (TPDO1 0x194)" grep -q ' can0 194#' "$tmp/io-canopen.log"
check "io canopen: ... and the lamps (RPDO1 0x214)" grep -q ' can0 214#' "$tmp/io-canopen.log"
check "io canopen: ... with the left valve (bit 3) beside the servo lamp (bit 0): 214#09" grep -q ' can0 214#09' "$tmp/io-canopen.log"
"$bin/c3-ctl" --socket "$tmp/none.sock" sim-io estop pressed >/dev/null 2>&1
rc=$?
check "io: sim-io with no controller: exit 3 (got $rc)" test $rc -eq 3

# --- --record DIR (issue 10 item 4): a live session kept, replayed in simulated time -------
# The recording with one hand the validator rejects (confidence 5): recorded, flagged.
/usr/bin/env python3 - "$rec" "$tmp/rec-in.v6.jsonl" <<'PY'
import gzip, json, sys
lines = [l for l in gzip.open(sys.argv[1], "rt") if '"hands"' in l]
bad = json.loads(lines[200])
bad["hands"][0]["confidence"] = 5
lines[200] = json.dumps(bad) + "\n"
open(sys.argv[2], "w").writelines(lines)
PY
"$bin/c3-teleop" --config "$tmp/live.toml" --bus sim --input "replay:$tmp/rec-in.v6.jsonl" \
  --servo-on --record "$tmp/session" --control-socket "$tmp/rec.sock" >"$tmp/rec.out" 2>&1
rc=$?
check "record: the live run ends with the replay, exit 0 (got $rc)" test $rc -eq 0
check "record: the directory has the frames, the telemetry and session.json" test -s "$tmp/session/frames.v6.jsonl.gz" -a -s "$tmp/session/telemetry.csv" -a -s "$tmp/session/telemetry-events.csv" -a -s "$tmp/session/session.json"
check "record: every frame the validator saw, the rejected one flagged" /usr/bin/env python3 - "$tmp/session" "$tmp/rec-in.v6.jsonl" <<'PY'
import gzip, json, sys
d = sys.argv[1]
rows = [json.loads(l) for l in gzip.open(d + "/frames.v6.jsonl.gz", "rt")]
src = [json.loads(l) for l in open(sys.argv[2])]
s = json.load(open(d + "/session.json"))
# The hand with confidence 5 is dropped from its frame: the frame is flagged with it.
rejected = [r for r in rows if not r["c3"]["accepted"] or r["c3"]["hands_rejected"] != 0]
ok = (len(rows) == len(src) == s["frames"]["recorded"] == s["input"]["frames_in"]
      and len(rejected) == 1 and rejected[0]["id"] == src[200]["id"]
      and rejected[0]["c3"]["hands_rejected"] == 1
      and s["input"]["validation"]["hands_rejected"] == 1
      and s["finished"] and s["frames"]["complete"] and s["final_state"] == "ServoOff")
sys.exit(0 if ok else f"{len(rows)} rows, {len(src)} source frames, session {s['frames']}, rejected {rejected[:1]}")
PY
# Replayed in simulated time, the recorded session gives the same setpoint sequence, tick
# by tick, as the frames it was made from.
"$bin/c3-teleop" --bus sim --input "replay:$tmp/session/frames.v6.jsonl.gz" --report "$tmp/rep-rec" \
  --telemetry "$tmp/rep-rec/tel.csv" --no-plots >/dev/null 2>&1
"$bin/c3-teleop" --bus sim --input "replay:$tmp/rec-in.v6.jsonl" --report "$tmp/rep-src" \
  --telemetry "$tmp/rep-src/tel.csv" --no-plots >/dev/null 2>&1
check "record: replayed, the same setpoints tick by tick as its source" cmp -s "$tmp/rep-rec/tel.csv" "$tmp/rep-src/tel.csv"
check "record: ... and a setpoint sequence that is not empty" test "$(wc -l <"$tmp/rep-rec/tel.csv")" -gt 1000
# report.html: the run's scenes at ui.rate_hz (30 Hz) over its telemetry's time, parsed from
# the page's data element, and three.js inline (report_browser_test.py plays it).
check "report: report.html holds a frame per 1/30 s of the run, and three.js" /usr/bin/env python3 - "$tmp/rep-src" <<'PY'
import csv, json, math, sys
d = sys.argv[1]
html = open(d + "/report.html", encoding="utf-8").read()
tag = '<script type="application/json" id="c3-report">'
i = html.rindex(tag) + len(tag)
data = json.loads(html[i:html.index("</script>", i)])
t = [float(r["t_s"]) for r in csv.DictReader(open(d + "/tel.csv"))]
want = math.floor((t[-1] - t[0]) * 30 + 1e-9) + 1
frames = data["frames"]
ok = (abs(len(frames) - want) <= 1 and data["model"]["rate_hz"] == 30
      and all(set(f) == {"scene", "state", "t_s"} for f in frames)
      and frames[-1]["state"] == "ServoOff" and 'REVISION="' in html)
sys.exit(0 if ok else f"{len(frames)} frames, {want} expected over {t[-1] - t[0]:.4f} s")
PY
"$bin/c3-teleop" --bus sim --input "replay:$rec" --record "$tmp/x" --telemetry "$tmp/x.csv" >/dev/null 2>&1
rc=$?
check "record: with --telemetry too, a usage error, exit 1 (got $rc)" test $rc -eq 1
"$bin/c3-teleop" --bus sim --input "replay:$rec" --record "$tmp/x" --report "$tmp/y" >/dev/null 2>&1
rc=$?
check "record: with --report, a usage error, exit 1 (got $rc)" test $rc -eq 1
"$bin/c3-teleop" --bus sim --input "replay:$rec" --record /proc/c3-no/where --control-socket "$tmp/rec2.sock" >"$tmp/rec-bad.out" 2>&1
rc=$?
check "record: a directory that cannot be made, exit 3 with the path (got $rc)" test $rc -eq 3
check "record: ... named" grep -q "/proc/c3-no/where" "$tmp/rec-bad.out"
# --analyse DIR: the recorded session's report, with the configuration it ran with.
check "record: the session's configuration kept in config.toml" grep -q '^period_ms = 1' "$tmp/session/config.toml"
"$bin/c3-teleop" --analyse "$tmp/session" --no-plots >"$tmp/an.out" 2>&1
rc=$?
check "analyse: the report of the recorded session, exit 0 (got $rc)" test $rc -eq 0
check "analyse: report.json, report.md and report.html in the session's directory, from its config" /usr/bin/env python3 -c "
import json, os, sys
r = json.load(open('$tmp/session/report.json'))
ok = (os.path.getsize('$tmp/session/report.md') > 0 and r['source'] == 'live session'
      and os.path.getsize('$tmp/session/report.html') > 0
      and r['rt_period_us'] == 1000 and r['left']['frames_evaluated'] > 100
      and r['rejections']['strength_out_of_range'] == 1 and r['session']['finished'])
sys.exit(0 if ok else 1)"
mkdir -p "$tmp/not-a-session"
"$bin/c3-teleop" --analyse "$tmp/not-a-session" >"$tmp/an-bad.out" 2>&1
rc=$?
check "analyse: a directory without session.json, exit 3 (got $rc)" test $rc -eq 3
check "... which names the file" grep -q "not-a-session/session.json" "$tmp/an-bad.out"
cp -r "$tmp/session" "$tmp/session-bad"
sed -i '5s/^[^,]*,/0.0x,/' "$tmp/session-bad/telemetry.csv"
"$bin/c3-teleop" --analyse "$tmp/session-bad" >"$tmp/an-bad.out" 2>&1
rc=$?
check "analyse: a telemetry row that does not parse, exit 3 (got $rc)" test $rc -eq 3
check "... with its file, line and column" grep -q "telemetry.csv:5: column t_s: not a number: '0.0x'" "$tmp/an-bad.out"
"$bin/c3-teleop" --analyse "$tmp/session" --input "replay:$rec" >/dev/null 2>&1
rc=$?
check "analyse: with --input, a usage error, exit 1 (got $rc)" test $rc -eq 1

# --- live: CANopen master against 12 in-process fake CiA 402 drives ----------------------
"$bin/c3-teleop" --config "$tmp/live.toml" --bus canopen --canopen-transport virtual \
  --input "replay:$rec" --control-socket "$tmp/co.sock" --servo-on --duration 20 \
  >"$tmp/co.out" 2>&1
rc=$?
check "canopen virtual: replay to the end, exit 0 (got $rc)" test $rc -eq 0
check "canopen virtual: reached Teleop" grep -q "Standby -> Teleop" "$tmp/co.out"
check "canopen virtual: ended in ServoOff" grep -q "stopped in ServoOff" "$tmp/co.out"

if [ $fail -ne 0 ]; then
  echo "--- live.out"; cat "$tmp/live.out"; echo "--- co.out"; cat "$tmp/co.out"
fi
exit $fail
