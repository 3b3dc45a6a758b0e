#!/usr/bin/env bash
# The real-kernel SocketCAN test: Debian's kernel under qemu (TCG) with a busybox
# initramfs, the CAN modules and two vcan interfaces; inside, 12 fake CiA 402 drives
# (c3-fake-drive, 6 per bus) and the master (c3-canopen-check: boot, servo on, CSP motion,
# an injected drive fault with its reset, servo off). canplayer then replays the master's
# candump log in the guest to prove the format. Then the controller itself: c3-teleop
# --bus canopen on vcan0/vcan1 against 12 fresh fake drives, replaying the bundled
# two-hand recording through servo on, teleoperation and a controlled stop. The host reads the guest console and
# passes only if the guest reports success; the candump log is copied out of the guest
# (gzip + base64 between markers on the console) into the build tree.
#
#   run_vm_test.sh <source dir> <guest build dir> <output dir>
#
# The guest binaries are built here, in their own sanitizer-free, statically linked build
# tree (the dev/clang presets build everything with ASan). Prerequisites come from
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
for tool in qemu-system-x86_64 busybox cpio gzip base64 cmake ninja g++ canplayer; do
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
  -DC3_EIGEN_NO_MALLOC_CHECK=OFF -DC3_TOML_HEADER_ONLY=ON -DZLIB_USE_STATIC_LIBS=ON \
  "-Dpkgcfg_lib_SODIUM_sodium=$(pkg-config --variable=libdir libsodium)/libsodium.a" \
  -DCMAKE_C_COMPILER=gcc -DCMAKE_CXX_COMPILER=g++ \
  -DCMAKE_EXE_LINKER_FLAGS=-static >"$out/guest-configure.log" 2>&1 ||
  { tail -n 30 "$out/guest-configure.log"; die "guest configure failed ($out/guest-configure.log)"; }
step "build c3-fake-drive, c3-canopen-check and c3-teleop (static)"
cmake --build "$gbuild" --target c3-fake-drive c3-canopen-check c3-teleop -j "$(nproc)" \
  >"$out/guest-build.log" 2>&1 ||
  { tail -n 40 "$out/guest-build.log"; die "guest build failed ($out/guest-build.log)"; }
for b in c3-fake-drive c3-canopen-check c3-teleop; do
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
mkdir -p "$root/data" "$root/etc"
cp "$src/data/three-claps.v6.jsonl.gz" "$root/data/"
# c3-teleop in an emulated guest: one vCPU (no pinning), a 2 ms period and wide timing
# supervision (TCG timing means nothing; the protocol and the program are what is checked).
cat >"$root/etc/c3-vm.toml" <<'TOML'
[rt]
period_us = 2000
cpu = -1
ik_cpu = -1
slip_max_consecutive = 1000
slip_max_per_second = 63
feedback_timeout_ms = 500.0
stale_max_ms = 500.0
[canopen]
interfaces = ["vcan0", "vcan1"]
sync_period_ticks = 2
heartbeat_timeout_ms = 500
tpdo_miss_limit = 10
tpdo_deadline_fraction = 1.0
drive_master_timeout_ms = 1000
frozen_cycles = 0
power_step_timeout_ms = 2000
TOML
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
  c3-canopen-check --iface vcan0,vcan1 --tick-us 1000 --sync-ticks 5 --seconds 2 --relaxed \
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
    --servo-on --duration 60 --control-socket /tmp/c3.sock >/tmp/teleop.txt 2>&1
  teleop_rc=$?
  kill $fd0 $fd1
  wait $fd0 $fd1
  echo "C3VM: c3-teleop --bus canopen (exit $teleop_rc):"
  sed 's/^/C3VM:   /' /tmp/teleop.txt
  grep -q "Standby -> Teleop" /tmp/teleop.txt || teleop_rc=98
  grep -q "stopped in ServoOff" /tmp/teleop.txt || teleop_rc=97
fi
echo "C3VM-RESULT check=$check_rc canplayer=$play_rc teleop=$teleop_rc"
sync
poweroff -f
INIT
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) >"$out/initramfs.gz"
step "initramfs $(du -h "$out/initramfs.gz" | cut -f1)"

# --- boot ----------------------------------------------------------------------------------
console="$out/console.log"
step "boot qemu (TCG); console in $console"
set +e
timeout 300 qemu-system-x86_64 -machine q35 -accel tcg -m 256 -smp 1 -nographic -no-reboot \
  -nic none -kernel "$cache/vmlinuz" -initrd "$out/initramfs.gz" \
  -append 'console=ttyS0 quiet panic=-1' </dev/null >"$console" 2>&1
qrc=$?
set -e
tr -d '\r' <"$console" >"$console.txt"
grep -v '^[A-Za-z0-9+/=]*$' "$console.txt" | grep -E '^(C3VM|check:|node|bus|RESULT|verdict)' || true
[ $qrc -eq 0 ] || die "qemu exited with $qrc (124 = timeout); see $console"

# --- the guest's verdict and its log -------------------------------------------------------
result=$(grep '^C3VM-RESULT' "$console.txt" | tail -n1 || true)
[ -n "$result" ] || die "the guest did not report a result; see $console"
log="$out/canopen-vm.candump.log"
rm -f "$log"
if grep -q '^C3VM-LOG-END' "$console.txt"; then
  sed -n '/^C3VM-LOG-BEGIN$/,/^C3VM-LOG-END$/p' "$console.txt" | sed '1d;$d' | base64 -d |
    gunzip >"$log" || die "the candump log from the guest did not decode"
fi
[ -s "$log" ] || die "no candump log came out of the guest"
lines=$(wc -l <"$log")
bad=$(grep -cvE '^\([0-9]{10}\.[0-9]{6}\) vcan[01] ([0-9A-F]{3}|[0-9A-F]{8})#([0-9A-F]{2})*$' "$log" || true)
syncs=$(grep -cE ' 080#$' "$log" || true)
sdo=$(grep -cE ' 6[0-7][0-9A-F]#' "$log" || true)
emcy=$(grep -cE ' 083#1023' "$log" || true)
echo "vm-test: candump log of the run: $log ($lines frames, $syncs SYNC, $sdo SDO requests, $emcy EMCY 0x2310)"
[ "$bad" -eq 0 ] || die "$bad lines of $log are not candump -L lines"
[ "$syncs" -gt 100 ] && [ "$sdo" -gt 300 ] && [ "$emcy" -ge 1 ] ||
  die "the log lacks the expected traffic (SYNC, boot SDO, the injected EMCY)"
case "$result" in
  "C3VM-RESULT check=0 canplayer=0 teleop=0") ;;
  *) die "guest reported '$result' (check = c3-canopen-check exit status, canplayer = replay, teleop = c3-teleop --bus canopen: 98 never reached Teleop, 97 did not end in ServoOff)" ;;
esac
step "PASS"
