#!/usr/bin/env bash
# The README's main command: set up, build (release preset) and run the controller's main
# job: the whole controller (IK task, 100 us RT task, supervisor, SimBus plant) in
# deterministic simulated time on the bundled two-hand Leap Motion recording, writing the
# seed's Chapter 5 report. The single-hand recording follows as a second report, then the
# synthetic recordings of scripts/synth_inputs.py (steps, circles, sine sweeps in position
# and orientation), generated into build/synth/, one report each.
#   C3_REPORT_DIR  where the reports go (default build/report)
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
cmake --preset release >/dev/null
# Only what the main job runs (the controller program; its plot script is copied at
# configure time), not the tests and benchmarks.
cmake --build --preset release --target c3-teleop

# The synthetic recordings (deterministic: the same bytes on every run).
python3 scripts/synth_inputs.py --out build/synth

out=${C3_REPORT_DIR:-build/report}
rc=0
for path in data/three-claps data/rollAndPitchWithEntry \
  build/synth/synth-steps build/synth/synth-circles build/synth/synth-sweeps; do
  rec=$(basename "${path}")
  echo
  echo "== main job: c3-teleop --bus sim --input replay:${path}.v6.jsonl.gz --report ${out}/${rec} =="
  ./build/release/bin/c3-teleop --bus sim --input "replay:${path}.v6.jsonl.gz" \
    --report "${out}/${rec}" --telemetry "${out}/${rec}/telemetry.csv" || rc=$?
  # The figures, as the report states them (tables and goals).
  sed -n '/^## left arm/,/^## Plots/p' "${out}/${rec}/report.md" | grep -v '^## Plots'
done
echo
echo "Reports (report.json, report.md, PNG plots, CSVs) are in ${out}/; exit code ${rc}"
echo "(0: no safety violation; 5: the independent audit found one; 4: ended in Fault)."
exit "${rc}"
