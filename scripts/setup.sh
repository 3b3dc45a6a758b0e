#!/usr/bin/env bash
# Installs everything the build, the tests and the main job need, from Debian 12's archive.
# Idempotent; run as root or with sudo. Used by run-main.sh and test-all.sh.
set -euo pipefail

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git
  # rebuilds of unchanged sources, also in a fresh clone on the same machine (cmake/C3Ccache.cmake)
  ccache
  g++-12 clang-14 libclang-rt-14-dev clang-format-14 clang-tidy-14
  # test and benchmark frameworks
  libgtest-dev libgmock-dev libbenchmark-dev valgrind
  # core dependencies
  libeigen3-dev
  # host-side libraries (config, CLI, JSON, WebSocket, crypto)
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libboost-dev libsodium-dev zlib1g-dev
  # ROS 2 over DDS (comms/dds): Eclipse Cyclone DDS and its IDL compiler (idlc)
  cyclonedds-dev cyclonedds-tools
  # reference kinematics for tests and benchmarks; the URDF test's parsers and check_urdf
  liborocos-kdl-dev libkdl-parser-dev liburdfdom-dev liburdfdom-tools
  # real-time and CAN tools, and the qemu guest for the real-kernel SocketCAN test
  rt-tests can-utils iproute2 qemu-system-x86 busybox-static cpio kmod xz-utils zstd
  # the deployment test: the Debian package (CPack: dpkg-shlibdeps, file), the unit check
  dpkg-dev file systemd
  # plots for the reports
  python3 python3-matplotlib python3-numpy
  # c3_kin_cli_test.py reads the URDF's YAML parameters
  python3-yaml
  # the operator page's 3D view (three.js, served by c3-teleop) and its headless browser test
  libjs-three chromium chromium-driver
)

export DEBIAN_FRONTEND=noninteractive
echo "setup: apt-get update"
$SUDO apt-get update -qq
echo "setup: apt-get install ${#PACKAGES[@]} packages (already installed ones are kept)"
$SUDO apt-get install -y -qq --no-install-recommends "${PACKAGES[@]}" >/dev/null
# The guest kernel of the real-SocketCAN VM test (tests/vm/): downloaded and unpacked, not
# installed.
echo "setup: guest kernel for the VM test"
$SUDO env C3_VM_CACHE="${C3_VM_CACHE:-/var/cache/c3-vm}" bash "$(dirname "$0")/../tests/vm/fetch_kernel.sh"
echo "setup: done"
