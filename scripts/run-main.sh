#!/usr/bin/env bash
# The README's main command: set up, build (release preset) and run the controller's
# main job. See README.md for what the main job is today.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release

echo
echo "== main job =="
echo "The teleoperation controller (c3-teleop) is not built yet. What exists is the"
echo "foundation: the system configuration and the host check the controller will run at"
echo "start-up. Running it:"
echo
rc=0
./build/release/bin/c3-rtcheck || rc=$?
echo
echo "c3-rtcheck exit code ${rc} (0: RT set-up possible, 2: normal-scheduling fallback)."
