#!/usr/bin/env bash
# Installs the build into a scratch root (DESTDIR) and checks what lands on the controller
# PC; then builds the Debian package with CPack and checks its contents and control data.
# Usage: install_test.sh BUILD_DIR BINDIR SYSCONFDIR PREFIX   (absolute install paths)
set -euo pipefail
build=$1 bindir=$2 sysconf=$3 prefix=$4
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
root=$work/root
fail() { echo "FAIL: $*" >&2; exit 1; }

echo "== cmake --install ${build} (DESTDIR=${root})"
DESTDIR=$root cmake --install "$build" >"$work/install.log" || { cat "$work/install.log"; fail "install"; }

# Every program the build made (firmware/ programs and their plot scripts are the c3-*
# files in build/bin) is installed, executable; the controller and its client above all.
programs=$(cd "$build/bin" && ls c3-*)
for p in $programs; do
  [ -x "$root$bindir/$p" ] || fail "$bindir/$p not installed or not executable"
done
for p in c3-teleop c3-ctl c3-teleop-plot.py; do
  echo "$programs" | grep -qx "$p" || fail "$p was not built"
done
echo "programs: $(echo $programs | wc -w) installed"
# No test or benchmark binary goes onto the controller PC.
if ls "$root$bindir" | grep -E '^(test_|bench_|fuzz_)'; then fail "test binaries installed"; fi

conf=$root$sysconf/c3/teleop.toml
[ -f "$conf" ] || fail "$sysconf/c3/teleop.toml missing"
# The installed config is the program's own defaults: it loads, and says the same back.
"$root$bindir/c3-teleop" --config "$conf" --print-config >"$work/again.toml" ||
  fail "the installed config does not load"
diff -u "$conf" "$work/again.toml" || fail "the installed config is not the defaults"
# Offline keys (the simulation's, ADR 0072) are not part of the deployed config.
! grep -qE '^\[(sim|report)\]' "$conf" || fail "the installed config has offline sections"
echo "installed config: $(grep -v '^#' "$conf" | grep -c ' = ') keys, loads and round-trips"

unit=$root$prefix/lib/systemd/system/c3-teleop.service
[ -f "$unit" ] || fail "systemd unit missing"
grep -qx "ExecStart=$bindir/c3-teleop --config $sysconf/c3/teleop.toml \$C3_TELEOP_ARGS" "$unit" ||
  fail "unexpected ExecStart in $unit: $(grep ExecStart "$unit")"
grep -qx "Restart=no" "$unit" || fail "the unit must not restart the controller by itself"
grep -qx "LimitMEMLOCK=infinity" "$unit" || fail "the unit must allow mlockall"
# systemd's own check of the unit, with its paths pointed into the scratch root.
command -v systemd-analyze >/dev/null || fail "systemd-analyze missing (scripts/setup.sh installs systemd)"
mkdir -p "$work/units"
sed -e "s#$bindir/#$root$bindir/#; s#$sysconf/#$root$sysconf/#g; /^Documentation=/d" "$unit" \
  >"$work/units/c3-teleop.service"
SYSTEMD_LOG_LEVEL=err systemd-analyze verify --man=no "$work/units/c3-teleop.service" ||
  fail "systemd-analyze verify"
echo "systemd unit: verified"

# The service's options, as systemd passes them: they parse, and the default CANopen
# topology they select stays within the bus-load limit (printed without touching a bus).
defaults=$root$sysconf/default/c3-teleop
[ -f "$defaults" ] || fail "$sysconf/default/c3-teleop missing"
C3_TELEOP_ARGS=$(sed -n 's/^C3_TELEOP_ARGS="\(.*\)"$/\1/p' "$defaults")
[ -n "$C3_TELEOP_ARGS" ] || fail "no C3_TELEOP_ARGS in $defaults"
# shellcheck disable=SC2086  # word splitting is what systemd does with $C3_TELEOP_ARGS
"$root$bindir/c3-teleop" --config "$conf" $C3_TELEOP_ARGS --bus-load >"$work/load.txt" ||
  fail "c3-teleop $C3_TELEOP_ARGS --bus-load"
verdict=$(grep '^verdict:' "$work/load.txt") || fail "no bus-load verdict printed"
case "$verdict" in "verdict: OK"*) ;; *) fail "$verdict" ;; esac
echo "service options: $C3_TELEOP_ARGS; $verdict"

echo "== cpack (DEB)"
(cd "$work" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/pkg" \
  -D CPACK_DEBIAN_COMPRESSION_TYPE=none >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; fail "cpack"; }
deb=$(ls "$work"/pkg/*.deb)
dpkg-deb --info "$deb" >"$work/info.txt" || fail "dpkg-deb --info"
grep -q "^ Package: c3-teleop$" "$work/info.txt" || fail "package name"
grep -q "^ Depends:.*libsodium" "$work/info.txt" || fail "Depends (dpkg-shlibdeps) misses libsodium"
dpkg-deb --contents "$deb" >"$work/contents.txt"
for f in ".$bindir/c3-teleop" ".$bindir/c3-ctl" ".$sysconf/c3/teleop.toml" \
         ".$prefix/lib/systemd/system/c3-teleop.service" ".$sysconf/default/c3-teleop"; do
  grep -q " $f\$" "$work/contents.txt" || fail "$f not in the package"
done
dpkg-deb --control "$deb" "$work/control"
grep -qx "$sysconf/c3/teleop.toml" "$work/control/conffiles" || fail "config is not a conffile"
echo "package: $(basename "$deb"), $(wc -l <"$work/contents.txt") entries"
echo "deploy: ok"
