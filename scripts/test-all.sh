#!/usr/bin/env bash
# The README's test command: set up, then build and run every test.
#   dev   (g++, Debug, ASan + UBSan)  all tests
#   tsan  (g++, ThreadSanitizer)      tests labelled tsan (the lock-free hand-offs)
#   clang (clang 14, ASan + UBSan)    all tests but vm and slow (dev runs those), with the
#                                     bounded libFuzzer runs
# Exits non-zero on the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."

# Each phase says how long it took, so a slow CI run shows where its time went.
phase_start=$(date +%s)
took() { echo "-- $1 took $(( $(date +%s) - phase_start )) s"; phase_start=$(date +%s); }

bash scripts/setup.sh
took "set-up"

jobs=$(nproc)
for preset in dev tsan clang; do
  echo "== ${preset}: configure and build =="
  cmake --preset "${preset}" >/dev/null
  if [ "${preset}" = tsan ]; then
    # Only what the tsan test preset runs (label tsan): see tests/CMakeLists.txt.
    cmake --build --preset tsan --target tsan_tests -j "${jobs}"
  else
    cmake --build --preset "${preset}" -j "${jobs}"
  fi
  took "${preset} build"
  echo "== ${preset}: test =="
  ctest --preset "${preset}" -j "${jobs}"
  took "${preset} tests"
done
echo "test-all: every test passed"
