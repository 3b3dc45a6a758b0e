#!/usr/bin/env bash
# The real-kernel SocketCAN test: Debian's kernel under qemu (TCG) with a busybox
# initramfs, the CAN modules and two vcan interfaces; inside, 12 fake CiA 402 drives
# (c3-fake-drive, 6 per bus) and the master (c3-canopen-check: boot, servo on, CSP motion,
# an injected drive fault with its reset, servo off). canplayer then replays the master's
# candump log in the guest to prove the format. Then the controller itself: c3-teleop
# --bus canopen on vcan0/vcan1 against 12 fresh fake drives, replaying the bundled
# two-hand recording through servo on, teleoperation and a controlled stop; and once more
# with `c3-ctl estop` during teleoperation, and last a whole operator's session (issue 10)
# with safety_io and the grippers on: a fake CiA 401 safety I/O node (c3-fake-drive
# --io-node 20, its inputs from a file: the buttons), the arms far from home, move-home,
# teleoperation, grip, the enabling switch, the e-stop button, reset, servo off. The host
# reads the guest console; the candump logs of the check, of the e-stop run and of the
# session (with its events) are copied out of the guest (gzip + base64 between markers on
# the console) into the build tree and checked for the CiA 402 stop sequences
# (check_cia402_stop.py: quick stop 0x0002, then 0x0000 only at standstill, never
# 0x0007/0x0006 after a quick stop; the e-stop run: 0x000F -> 0x0002 -> 0x0000 on every
# drive) and the session's states and CiA 402 / 401 traffic (tests/teleop/check_session.py).
#
# A TCG guest is no real-time system and a busy host slows it further (issue 15 item 9):
# c3-teleop runs in the guest at a 10 ms RT period with SYNC every tick, and the outcome
# is classified. "The host was too slow" is a Fault whose cause is timing only: slip_budget,
# or drive_fault with nothing but heartbeat/TPDO timing bits (and EMCY 0x8130, the drive's
# own heartbeat-consumer timeout) while the guest slipped. Then the boot is retried once,
# and if the retry is slow too the test is skipped (exit 77) with the slip figures. Any
# other Fault, a wrong end state or a wrong CiA 402 sequence fails the test.
#
#   run_vm_test.sh <source dir> <guest build dir> <output dir>
#
# The guest binaries are built here, in their own sanitizer-free, statically linked build
# tree (the dev/clang presets build everything with ASan), without DDS (Debian has no static
# Cyclone DDS; the guest test does not use it). Prerequisites come from
# scripts/setup.sh (qemu, busybox-static, cpio, can-utils, and the guest kernel fetched by
# tests/vm/fetch_kernel.sh); a missing one fails the test, it is never skipped.
set -euo pipefail

src=$(cd "$1" && pwd)
gbuild=$2
out=$3
cache="${C3_VM_CACHE:-/var/cache/c3-vm}/kernel"
t_start=$(date +%s)
mkdir -p "$out"
out=$(cd "$out" && pwd)

die() {
  echo "vm-test: FAIL: $*" >&2
  exit 1
}
step() { echo "vm-test: [$(($(date +%s) - t_start)) s] $*"; }

# --- prerequisites (never skipped) -------------------------------------------------------
for tool in qemu-system-x86_64 busybox cpio gzip base64 cmake ninja g++ canplayer python3; do
  command -v "$tool" >/dev/null || die "'$tool' not found: run scripts/setup.sh"
done
busybox=$(command -v busybox)
if ldd "$busybox" >/dev/null 2>&1; then
  die "$busybox is dynamically linked: install busybox-static (scripts/setup.sh)"
fi
for f in vmlinuz modules/can.ko modules/can-raw.ko modules/can-dev.ko modules/vcan.ko; do
  [ -f "$cache/$f" ] || die "guest kernel file $cache/$f missing: run scripts/setup.sh (tests/vm/fetch_kernel.sh)"
done
step "guest kernel linux-image-$(cat "$cache/ABI")-amd64 from $cache"

# --- guest binaries: Release, no sanitizers, static ---------------------------------------
step "configure the guest build in $gbuild"
rm -f "$gbuild/CMakeCache.txt"  # the static-link choices below must not come from an old cache
cmake -S "$src" -B "$gbuild" -G Ninja \
  -DCMAKE_BUILD_TYPE=Release -DC3_SANITIZE= -DC3_BUILD_TESTS=OFF -DC3_BUILD_BENCHMARKS=OFF \
  -DC3_EIGEN_NO_MALLOC_CHECK=OFF -DC3_TOML_HEADER_ONLY=ON -DZLIB_USE_STATIC_LIBS=ON -DC3_WITH_DDS=OFF \
  "-Dpkgcfg_lib_SODIUM_sodium=$(pkg-config --variable=libdir libsodium)/libsodium.a" \
  -DCMAKE_C_COMPILER=gcc -DCMAKE_CXX_COMPILER=g++ \
  -DCMAKE_EXE_LINKER_FLAGS=-static >"$out/guest-configure.log" 2>&1 ||
  { tail -n 30 "$out/guest-configure.log"; die "guest configure failed ($out/guest-configure.log)"; }
step "build c3-fake-drive, c3-canopen-check, c3-teleop and c3-ctl (static)"
cmake --build "$gbuild" --target c3-fake-drive c3-canopen-check c3-teleop c3-ctl -j "$(nproc)" \
  >"$out/guest-build.log" 2>&1 ||
  { tail -n 40 "$out/guest-build.log"; die "guest build failed ($out/guest-build.log)"; }
for b in c3-fake-drive c3-canopen-check c3-teleop c3-ctl; do
  if ldd "$gbuild/bin/$b" >/dev/null 2>&1; then
    die "$gbuild/bin/$b is not statically linked"
  fi
done

# --- initramfs -----------------------------------------------------------------------------
root="$out/initramfs"
rm -rf "$root"
mkdir -p "$root"/{bin,sbin,proc,sys,dev,tmp,lib/c3mod,usr/bin}
cp "$busybox" "$root/bin/busybox"
cp "$cache"/modules/*.ko "$root/lib/c3mod/"
cp "$gbuild/bin/c3-fake-drive" "$gbuild/bin/c3-canopen-check" "$root/usr/bin/"
strip -o "$root/usr/bin/c3-teleop" "$gbuild/bin/c3-teleop"
strip -o "$root/usr/bin/c3-ctl" "$gbuild/bin/c3-ctl"
mkdir -p "$root/data" "$root/etc"
cp "$src/data/three-claps.v6.jsonl.gz" "$root/data/"
# c3-teleop in an emulated guest: one vCPU (no pinning) and a 10 ms RT period (the longest
# rt.period_ms allows: a TCG guest on a busy host held 2 ms with hundreds of slips), SYNC
# and PDO exchange every tick (10 ms; the drives interpolate over 0x60C2 = 10 ms), TPDOs
# on time within the whole period and missing after 10 periods (100 ms), heartbeats lost
# after 500 ms (50 periods; master heartbeat every 20 ms), the drives' own master
# timeout 1 s, and a slip budget of half the ticks: timing supervision wide enough for an
# emulator, still bounded. The following-error limit grows with the period: the feedback
# lags the setpoint by up to 3 periods (exchange, the drive's interpolation, the TPDO), 30
# ms, and J6 at its cap (720 deg/s) moves 21.6 deg in that time; 45 deg leaves room for a
# slip. (The default, 14.3 deg, is for the deployed 2.5 ms exchange.) The protocol and
# the program are what is checked.
cat >"$root/etc/c3-vm.toml" <<'TOML'
[rt]
period_ms = 10.0
following_error_max_deg = 45.0
cpu = -1
ik_cpu = -1
slip_max_consecutive = 50
slip_max_per_second = 50
feedback_timeout_ms = 500.0
stale_max_ms = 500.0
[bus]
exchange_period_ticks = 1
[canopen]
interfaces = ["vcan0", "vcan1"]
heartbeat_timeout_ms = 500
tpdo_miss_limit = 10
tpdo_deadline_fraction = 1.0
drive_master_timeout_ms = 1000
frozen_cycles = 0
power_step_timeout_ms = 2000
log = "/tmp/teleop-can.log"
[jog]
# Hold-to-run within 100 ms (ADR 0099) with 10 ms ticks: 20 ms + 3 ticks + the 40 ms ramp.
timeout_ms = 20.0
TOML
sed 's#/tmp/teleop-can.log#/tmp/estop-can.log#' "$root/etc/c3-vm.toml" >"$root/etc/c3-vm-estop.toml"
# The safety I/O run: the controller acts on the CiA 401 node (a c3-fake-drive process).
{ sed 's#/tmp/teleop-can.log#/tmp/io-can.log#' "$root/etc/c3-vm.toml"
  printf '[safety_io]\nenabled = true\n[gripper]\nenabled = true\n[input.replay]\nloop = true\n'; } >"$root/etc/c3-vm-io.toml"
# canplayer (dynamic) with its loader and libc, to replay the log inside the guest.
cp "$(command -v canplayer)" "$root/usr/bin/"
for lib in $(ldd "$(command -v canplayer)" | grep -o '/[^ ]*'); do
  mkdir -p "$root$(dirname "$lib")"
  cp -L "$lib" "$root$lib"
done
cat >"$root/init" <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin:/usr/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev 2>/dev/null
mount -t tmpfs tmp /tmp
echo "C3VM: guest up, kernel $(uname -r)"
ok=1
for m in can can-raw can-dev vcan; do
  insmod /lib/c3mod/$m.ko || { echo "C3VM: insmod $m failed"; ok=0; }
done
for i in 0 1; do
  ip link add dev vcan$i type vcan && ip link set vcan$i up || { echo "C3VM: vcan$i failed"; ok=0; }
done
check_rc=99
play_rc=99
if [ $ok = 1 ]; then
  c3-fake-drive --iface vcan0 --nodes 1-6 --start-counts-per-node 100000 >/tmp/fd0.txt 2>&1 &
  fd0=$!
  c3-fake-drive --iface vcan1 --nodes 1-6 --start-counts-per-node -100000 >/tmp/fd1.txt 2>&1 &
  fd1=$!
  c3-canopen-check --iface vcan0,vcan1 --tick-us 2000 --sync-ticks 5 --seconds 2 --relaxed \
    --inject-fake-fault --socketcan-selftest --log /tmp/c3-canopen.log
  check_rc=$?
  kill $fd0 $fd1
  wait $fd0 $fd1
  echo "C3VM: fake drives on vcan0:"; cat /tmp/fd0.txt
  echo "C3VM: fake drives on vcan1:"; cat /tmp/fd1.txt
  if [ -s /tmp/c3-canopen.log ]; then
    echo "C3VM: $(wc -l </tmp/c3-canopen.log) log lines; canplayer replays them"
    canplayer -t -I /tmp/c3-canopen.log
    play_rc=$?
    echo "C3VM-LOG-BEGIN"
    gzip -c /tmp/c3-canopen.log | base64
    echo "C3VM-LOG-END"
  fi
fi
teleop_rc=99
if [ $ok = 1 ]; then
  # The drives stand at the controller's teleop home pose (J5 at 90 deg) and follow faster
  # than Table 4.1, so that only the controller's caps shape the motion.
  c3-fake-drive --iface vcan0 --nodes 1-6 --start-deg 0,0,0,0,90,0 --max-deg-s 1200 >/tmp/tfd0.txt 2>&1 &
  fd0=$!
  c3-fake-drive --iface vcan1 --nodes 1-6 --start-deg 0,0,0,0,90,0 --max-deg-s 1200 >/tmp/tfd1.txt 2>&1 &
  fd1=$!
  c3-teleop --config /etc/c3-vm.toml --bus canopen --input replay:/data/three-claps.v6.jsonl.gz \
    --servo-on --duration 60 --control-socket /tmp/c3.sock --telemetry /tmp/tel.csv \
    >/tmp/teleop.txt 2>&1
  teleop_rc=$?
  kill $fd0 $fd1
  wait $fd0 $fd1
  echo "C3VM: c3-teleop --bus canopen (exit $teleop_rc):"
  sed 's/^/C3VM:   /' /tmp/teleop.txt
  # What the host needs to tell a slow host from a misbehaving controller: the faults with
  # their bus bits, the slips, and every EMCY of the run.
  echo "C3VM-T-SLIPS $(grep -c ',slip,' /tmp/tel-events.csv)"
  grep ',fault,' /tmp/tel-events.csv | sed 's/^/C3VM-T-FAULT /'
  grep -E ' (08[1-9A-F]|0[9A-F][0-9A-F])#' /tmp/teleop-can.log | sed 's/^/C3VM-T-EMCY /'
  grep -q "Standby -> Teleop" /tmp/teleop.txt || teleop_rc=98
  grep -q "stopped in ServoOff" /tmp/teleop.txt || teleop_rc=97
fi
estop_rc=99
if [ $ok = 1 ]; then
  # The e-stop through the whole path: c3-ctl -> control socket -> RT task -> Fault ->
  # quick stop on both buses, while the arms teleoperate.
  c3-fake-drive --iface vcan0 --nodes 1-6 --start-deg 0,0,0,0,90,0 --max-deg-s 1200 >/tmp/efd0.txt 2>&1 &
  fd0=$!
  c3-fake-drive --iface vcan1 --nodes 1-6 --start-deg 0,0,0,0,90,0 --max-deg-s 1200 >/tmp/efd1.txt 2>&1 &
  fd1=$!
  c3-teleop --config /etc/c3-vm-estop.toml --bus canopen --input replay:/data/three-claps.v6.jsonl.gz \
    --servo-on --duration 60 --control-socket /tmp/c3e.sock --telemetry /tmp/etel.csv \
    >/tmp/estop.txt 2>&1 &
  tp=$!
  i=0
  # (its stdout is buffered: ask the controller itself)
  while [ $i -lt 600 ] && ! c3-ctl --socket /tmp/c3e.sock status 2>/dev/null | grep -q '"Teleop"'; do
    sleep 0.1
    i=$((i + 1))
  done
  sleep 0.3
  c3-ctl --socket /tmp/c3e.sock --timeout-ms 10000 estop >/tmp/estop-ctl.txt 2>&1
  ctl_rc=$?
  wait $tp
  estop_rc=$?
  kill $fd0 $fd1
  wait $fd0 $fd1
  echo "C3VM: c3-ctl estop (exit $ctl_rc): $(cat /tmp/estop-ctl.txt)"
  echo "C3VM: c3-teleop with an e-stop (exit $estop_rc):"
  sed 's/^/C3VM:   /' /tmp/estop.txt
  echo "C3VM-E-SLIPS $(grep -c ',slip,' /tmp/etel-events.csv)"
  grep ',fault,' /tmp/etel-events.csv | sed 's/^/C3VM-E-FAULT /'
  grep -E ' (08[1-9A-F]|0[9A-F][0-9A-F])#' /tmp/estop-can.log | sed 's/^/C3VM-E-EMCY /'
  [ $ctl_rc = 0 ] || estop_rc=96
  grep -q "stopped in Fault" /tmp/estop.txt || estop_rc=95
  if [ -s /tmp/estop-can.log ]; then
    echo "C3VM-ELOG-BEGIN"
    gzip -c /tmp/estop-can.log | base64
    echo "C3VM-ELOG-END"
  fi
fi
io_rc=99
if [ $ok = 1 ]; then
  # A whole operator's session (issue 10), with the safety I/O node (c3-fake-drive --io-node
  # 20 on vcan0, its inputs read from a file: the buttons) and the grippers' valves on it:
  # the arms start far from home -> servo-on -> move-home -> the hands engage (Teleop) ->
  # grip close both, grip open left -> the enabling switch released (controlled stop) ->
  # the e-stop button (Fault) -> released, reset -> servo-on -> servo-off (ServoOff).
  # The host checks the states and the CiA 402 / 401 traffic (tests/teleop/check_session.py).
  echo 23 >/tmp/io-inputs  # 0x17: e-stop released on both channels, enabling held, door closed
  far=30,15,-20,40,50,-30
  c3-fake-drive --iface vcan0 --nodes 1-6 --start-deg $far --max-deg-s 1200 \
    --io-node 20 --io-inputs-file /tmp/io-inputs >/tmp/ifd0.txt 2>&1 &
  fd0=$!
  c3-fake-drive --iface vcan1 --nodes 1-6 --start-deg $far --max-deg-s 1200 >/tmp/ifd1.txt 2>&1 &
  fd1=$!
  c3-teleop --config /etc/c3-vm-io.toml --bus canopen --input replay:/data/three-claps.v6.jsonl.gz \
    --duration 240 --control-socket /tmp/c3i.sock --telemetry /tmp/itel.csv >/tmp/io.txt 2>&1 &
  tp=$!
  ictl() { c3-ctl --socket /tmp/c3i.sock --timeout-ms 10000 "$@" >>/tmp/io-ctl.txt 2>&1; }
  # waitst PATTERN: until the (pretty-printed) status has PATTERN, at most 60 s
  waitst() {
    i=0
    while [ $i -lt 600 ] && ! c3-ctl --socket /tmp/c3i.sock status 2>/dev/null | grep -q "$1"; do
      sleep 0.1
      i=$((i + 1))
    done
    [ $i -lt 600 ] || { echo "C3VM: the session never showed $1"; io_rc=94; }
  }
  session_ok=1
  waitst '"state": "ServoOff"'
  ictl servo-on || session_ok=0
  waitst '"state": "Standby"'
  ictl move-home both || session_ok=0
  waitst '"done": 2'
  waitst '"state": "Teleop"'
  sleep 2
  ictl grip close both || session_ok=0
  sleep 0.3
  ictl grip open left || session_ok=0
  sleep 0.3
  echo 19 >/tmp/io-inputs  # 0x13: the enabling switch released
  waitst '"enabled": false'
  waitst '"state": "Standby"'
  sleep 0.5
  echo 16 >/tmp/io-inputs  # 0x10: the e-stop pressed (both channels open)
  waitst '"state": "Fault"'
  sleep 0.5
  echo 19 >/tmp/io-inputs  # released
  waitst '"estop": false'
  ictl reset || session_ok=0
  waitst '"state": "ServoOff"'
  ictl servo-on || session_ok=0
  waitst '"state": "Standby"'
  ictl servo-off || session_ok=0
  waitst '"state": "ServoOff"'
  kill -TERM $tp
  wait $tp
  io_rc=$?
  [ $session_ok = 1 ] || io_rc=93
  kill $fd0 $fd1
  wait $fd0 $fd1
  echo "C3VM: the session (exit $io_rc); c3-ctl said:"
  sed 's/^/C3VM:   /' /tmp/io-ctl.txt | grep -E '"(accepted|refused|reason|error)"' || true
  sed 's/^/C3VM:   /' /tmp/io.txt
  echo "C3VM: fake nodes on vcan0:"; cat /tmp/ifd0.txt
  echo "C3VM-I-SLIPS $(grep -c ',slip,' /tmp/itel-events.csv)"
  grep ',fault,' /tmp/itel-events.csv | sed 's/^/C3VM-I-FAULT /'
  grep -E ' (08[1-9A-F]|0[9A-F][0-9A-F])#' /tmp/io-can.log | sed 's/^/C3VM-I-EMCY /'
  grep -q "stopped in ServoOff" /tmp/io.txt || [ $io_rc != 0 ] || io_rc=92
  if [ -s /tmp/io-can.log ]; then
    echo "C3VM-ILOG-BEGIN"
    gzip -c /tmp/io-can.log | base64
    echo "C3VM-ILOG-END"
    echo "C3VM-IEV-BEGIN"
    gzip -c /tmp/itel-events.csv | base64
    echo "C3VM-IEV-END"
  fi
fi
echo "C3VM-RESULT check=$check_rc canplayer=$play_rc teleop=$teleop_rc estop=$estop_rc io=$io_rc"
sync
poweroff -f
INIT
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) >"$out/initramfs.gz"
step "initramfs $(du -h "$out/initramfs.gz" | cut -f1)"

# --- boot, and the guest's verdict ---------------------------------------------------------
# classify PREFIX: prints "ok", "slow: ..." or "bad: ..." for one c3-teleop run of the guest
# (T = teleoperation to ServoOff, E = the e-stop run, I = the whole session), from
# its fault events and EMCYs.
classify() {
  local p=$1 want=$2 txt=$console.txt slips faults first reason bits emcy_other
  slips=$(grep "^C3VM-$p-SLIPS " "$txt" | awk '{print $2}' || true)
  slips=${slips:-0}
  faults=$(grep "^C3VM-$p-FAULT " "$txt" | cut -d' ' -f2- || true)
  first=$(echo "$faults" | head -n1 || true)
  # events CSV: t_s,tick,source,kind,arm,joint,value(reason),limit(bus fault bits)
  reason=$(echo "$first" | cut -d, -f7)
  bits=$(echo "$first" | cut -d, -f8)
  bits=$(printf '%d' "${bits:-0}" 2>/dev/null || echo 0)
  # EMCY codes other than 0x8130 (heartbeat consumer: the drive missed the master's
  # heartbeat) are a drive or controller problem, not the host's speed.
  emcy_other=$(grep "^C3VM-$p-EMCY " "$txt" | grep -vE '#3081' | grep -vE '#0000' | head -n3 || true)
  if [ "$want" = "none" ] && [ -z "$first" ]; then echo "ok"; return; fi
  if [ "$want" != "none" ] && [ "$reason" = "$want" ]; then echo "ok"; return; fi
  # timing-only bus bits: drive(1, via EMCY 0x8130), emergency(2, likewise), heartbeat lost
  # (4), feedback missing (8), rx overflow (0x80), protocol (0x800: a late heartbeat state),
  # warning (0x1000).
  local timing_bits=$((0x1 | 0x2 | 0x4 | 0x8 | 0x80 | 0x800 | 0x1000))
  # The I/O node silent on a host too slow for the guest (its TPDOs or heartbeat late).
  if [ "$reason" = "slip_budget" ] || { [ "$reason" = "safety_io_lost" ] && [ "$slips" -gt 0 ]; } ||
    { [ "$reason" = "drive_fault" ] && [ "$slips" -gt 0 ] && [ -z "$emcy_other" ] &&
      [ $((bits & ~timing_bits)) -eq 0 ] && [ "$bits" -ne 0 ]; }; then
    echo "slow: $p run ended in Fault $reason (bus faults 0x$(printf '%X' "$bits")) after $slips slips"
    return
  fi
  echo "bad: $p run: first fault '${first:-none}' (want $want), slips $slips${emcy_other:+, EMCY $emcy_other}"
}

console="$out/console.log"
for attempt in 1 2; do
  step "boot qemu (TCG), attempt $attempt; console in $console"
  set +e
  timeout 300 qemu-system-x86_64 -machine q35 -accel tcg -m 256 -smp 1 -nographic -no-reboot \
    -nic none -kernel "$cache/vmlinuz" -initrd "$out/initramfs.gz" \
    -append 'console=ttyS0 quiet panic=-1' </dev/null >"$console" 2>&1
  qrc=$?
  set -e
  tr -d '\r' <"$console" >"$console.txt"
  grep -v '^[A-Za-z0-9+/=]*$' "$console.txt" | grep -E '^(C3VM|check:|node|bus|RESULT|verdict)' || true
  [ $qrc -eq 0 ] || die "qemu exited with $qrc (124 = timeout); see $console"
  result=$(grep '^C3VM-RESULT' "$console.txt" | tail -n1 || true)
  [ -n "$result" ] || die "the guest did not report a result; see $console"
  t_class=$(classify T none)
  e_class=$(classify E estop)
  i_class=$(classify I estop_input)
  echo "vm-test: attempt $attempt: teleoperation: $t_class; e-stop run: $e_class; session: $i_class"
  case "$t_class$e_class$i_class" in
    *bad:*) die "the controller misbehaved: $t_class; $e_class; $i_class (guest: '$result')" ;;
    *slow:*)
      slow="$t_class; $e_class; $i_class"
      cp "$console" "$out/console-attempt$attempt.log"
      [ $attempt = 1 ] && { echo "vm-test: the host was too slow for the guest ($slow): retrying once"; continue; }
      ;;
    *) slow="" ;;
  esac
  break
done

# --- the logs: format, traffic, CiA 402 stop sequences -------------------------------------
log="$out/canopen-vm.candump.log"
elog="$out/estop-vm.candump.log"
ilog="$out/session-vm.candump.log"
iev="$out/session-vm-events.csv"
rm -f "$log" "$elog" "$ilog" "$iev"
extract() {  # extract BEGIN-MARKER END-MARKER FILE
  if grep -q "^$2\$" "$console.txt"; then
    sed -n "/^$1\$/,/^$2\$/p" "$console.txt" | sed '1d;$d' | base64 -d | gunzip >"$3" ||
      die "the candump log between $1 and $2 did not decode"
  fi
}
extract C3VM-LOG-BEGIN C3VM-LOG-END "$log"
extract C3VM-ELOG-BEGIN C3VM-ELOG-END "$elog"
extract C3VM-ILOG-BEGIN C3VM-ILOG-END "$ilog"
extract C3VM-IEV-BEGIN C3VM-IEV-END "$iev"
[ -s "$log" ] || die "no candump log came out of the guest"
lines=$(wc -l <"$log")
bad=$(grep -cvE '^\([0-9]{10}\.[0-9]{6}\) vcan[01] ([0-9A-F]{3}|[0-9A-F]{8})#([0-9A-F]{2})*$' "$log" || true)
syncs=$(grep -cE ' 080#$' "$log" || true)
sdo=$(grep -cE ' 6[0-7][0-9A-F]#' "$log" || true)
emcy=$(grep -cE ' 083#1023' "$log" || true)
echo "vm-test: candump log of the check: $log ($lines frames, $syncs SYNC, $sdo SDO requests, $emcy EMCY 0x2310 = the fault the check injects into node 3 on purpose)"
[ "$bad" -eq 0 ] || die "$bad lines of $log are not candump -L lines"
[ "$syncs" -gt 100 ] && [ "$sdo" -gt 300 ] && [ "$emcy" -ge 1 ] ||
  die "the log lacks the expected traffic (SYNC, boot SDO, the injected EMCY)"
case "$result" in
  "C3VM-RESULT check=0 canplayer=0 "*) ;;
  *) die "guest reported '$result' (check = c3-canopen-check exit status, canplayer = replay)" ;;
esac
# The check: the injected fault quick-stops the other five drives of the left arm (node 3
# itself is in Fault). 10 ms SYNC: standstill within 0.01 rad/s x 10 ms = 209 counts (x 2).
python3 "$src/tests/vm/check_cia402_stop.py" "$log" --min-quick-stops 5 --max-step 420 ||
  die "CiA 402 stop sequence wrong in $log"
if [ -n "$slow" ]; then
  echo "vm-test: SKIP: the host was too slow for the qemu guest twice ($slow); the CiA 402 check of the c3-canopen-check run passed, the c3-teleop runs are not judged"
  exit 77
fi
[ -s "$elog" ] || die "no candump log of the e-stop run came out of the guest"
# The e-stop run: every drive's last enable ends 0x000F -> 0x0002 -> 0x0000, 0x0000 at
# standstill (10 ms SYNC: 0.01 rad/s x 10 ms = 209 counts, x 2).
python3 "$src/tests/vm/check_cia402_stop.py" "$elog" --estop --min-quick-stops 12 --max-step 420 ||
  die "CiA 402 e-stop sequence wrong in $elog"
[ -s "$ilog" ] && [ -s "$iev" ] || die "no candump log or events of the session came out of the guest"
# The session: its states, grips, the one fault (estop_input) and the CiA 402 / 401
# traffic in order, as on the virtual bus (test_teleop_session); the quick stops of the
# e-stop reach standstill before 0x0000 (10 ms SYNC: 209 counts, x 2).
python3 "$src/tests/teleop/check_session.py" "$iev" "$ilog" vcan0 vcan1 ||
  die "the session's states or traffic are wrong ($iev, $ilog)"
python3 "$src/tests/vm/check_cia402_stop.py" "$ilog" --min-quick-stops 12 --max-step 420 ||
  die "CiA 402 stop sequence wrong in $ilog"
echo "vm-test: the session: $ilog ($(grep -cE ' vcan0 194#' "$ilog") TPDO1 of the I/O node, $(grep -cE ' vcan0 214#' "$ilog") RPDO1 to it)"
case "$result" in
  "C3VM-RESULT check=0 canplayer=0 teleop=0 estop=4 io=0") ;;
  *) die "guest reported '$result' (teleop = c3-teleop --bus canopen: 98 never reached Teleop, 97 did not end in ServoOff; estop = the e-stop run: 4 = ended in Fault as it must, 96 c3-ctl estop failed, 95 not in Fault; io = the session: 0 = ended in ServoOff, 94 a state never came, 93 a command refused, 92 did not end in ServoOff)" ;;
esac
step "PASS"
