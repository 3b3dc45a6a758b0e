#!/usr/bin/env bash
# Fetches Debian's current amd64 kernel image package and unpacks what the VM test needs
# (vmlinuz and the SocketCAN modules can, can-raw, can-dev, vcan) into the cache:
#   ${C3_VM_CACHE:-/var/cache/c3-vm}/kernel/{vmlinuz,modules/*.ko,ABI}
# Called by scripts/setup.sh; idempotent (does nothing when the cached ABI is current).
# The package is only downloaded and unpacked (apt-get download + dpkg-deb), never
# installed: the host's own kernel is untouched.
set -euo pipefail

cache="${C3_VM_CACHE:-/var/cache/c3-vm}"
dest="$cache/kernel"
abi=$(apt-cache depends linux-image-amd64 2>/dev/null |
      sed -n 's/.*Depends: linux-image-\([0-9][^ ]*\)-amd64$/\1/p' | head -n1)
if [ -z "$abi" ]; then
  echo "fetch_kernel: cannot find the kernel ABI (apt-cache depends linux-image-amd64)" >&2
  exit 1
fi
if [ -f "$dest/ABI" ] && [ "$(cat "$dest/ABI")" = "$abi" ] && [ -f "$dest/vmlinuz" ]; then
  echo "fetch_kernel: linux-image-$abi-amd64 already in $dest"
  exit 0
fi
echo "fetch_kernel: linux-image-$abi-amd64 -> $dest"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
chmod 755 "$work"
(cd "$work" && apt-get download -q "linux-image-$abi-amd64" 2>&1 | grep -v "^W: Download is performed unsandboxed" || true)
deb=$(ls "$work"/linux-image-"$abi"-amd64_*.deb 2>/dev/null | head -n1)
if [ -z "$deb" ]; then
  echo "fetch_kernel: apt-get download linux-image-$abi-amd64 failed" >&2
  exit 1
fi
mkdir -p "$work/x"
dpkg-deb --fsys-tarfile "$deb" | tar -x -C "$work/x" \
  "./boot/vmlinuz-$abi-amd64" \
  --wildcards "./lib/modules/$abi-amd64/kernel/net/can/can.ko*" \
  "./lib/modules/$abi-amd64/kernel/net/can/can-raw.ko*" \
  "./lib/modules/$abi-amd64/kernel/drivers/net/can/dev/can-dev.ko*" \
  "./lib/modules/$abi-amd64/kernel/drivers/net/can/vcan.ko*"
rm -rf "$dest.new"
mkdir -p "$dest.new/modules"
cp "$work/x/boot/vmlinuz-$abi-amd64" "$dest.new/vmlinuz"
for m in can can-raw can-dev vcan; do
  f=$(find "$work/x/lib/modules" -name "$m.ko*" | head -n1)
  if [ -z "$f" ]; then
    echo "fetch_kernel: module $m not in the package" >&2
    exit 1
  fi
  # busybox insmod loads plain .ko files only: decompress .ko.xz / .ko.zst / .ko.gz.
  case "$f" in
    *.ko) cp "$f" "$dest.new/modules/$m.ko" ;;
    *.ko.xz) xz -dc "$f" > "$dest.new/modules/$m.ko" ;;
    *.ko.zst) zstd -qdc "$f" > "$dest.new/modules/$m.ko" ;;
    *.ko.gz) gzip -dc "$f" > "$dest.new/modules/$m.ko" ;;
    *) echo "fetch_kernel: unknown module format $f" >&2; exit 1 ;;
  esac
done
echo "$abi" > "$dest.new/ABI"
rm -rf "$dest"
mkdir -p "$cache"
mv "$dest.new" "$dest"
echo "fetch_kernel: ok ($(du -sh "$dest" | cut -f1))"
