#!/usr/bin/env bash
# scripts/synth_inputs.py: the generator writes every synthetic recording, deterministically,
# and the controller takes them: every frame of the short steps recording is accepted (no
# parse error, no rejection), both arms engage and are evaluated, and the audit finds no
# violation. The full-length recordings are the main job's (scripts/run-main.sh).
# Usage: synth_test.sh BIN_DIR SOURCE_DIR WORK_DIR
set -uo pipefail
bin=$1
src=$2
work=$3
gen="$src/scripts/synth_inputs.py"
rm -rf "$work"
mkdir -p "$work"
fail=0
check() {  # check NAME CONDITION...
  local name=$1
  shift
  if "$@"; then echo "ok   $name"; else echo "FAIL $name"; fail=1; fi
}

# --- the generator ---------------------------------------------------------------------
python3 "$gen" --list --out "$work/a" >"$work/list.txt"
check "--list: exit 0" test $? -eq 0
check "--list: three files, both hands each" test "$(grep -c '^synth-.*\.v6\.jsonl\.gz' "$work/list.txt")" -eq 3 -a \
  "$(grep -c '^  \(left\|right\) hand:' "$work/list.txt")" -eq 6
check "--list: writes nothing" test ! -e "$work/a"
python3 "$gen" --out "$work/a" >"$work/gen.txt"
check "full set: exit 0" test $? -eq 0
for name in synth-steps synth-circles synth-sweeps; do
  check "full set: $name written" test -s "$work/a/$name.v6.jsonl.gz"
done
python3 "$gen" --out "$work/b" >/dev/null
check "deterministic: same bytes twice" diff -r -q "$work/a" "$work/b"
python3 "$gen" --out "$work/c" --only synth-nothing >/dev/null 2>&1
check "unknown --only: exit 2" test $? -eq 2
python3 "$gen" --out "$work/short" --short --only synth-steps >/dev/null
check "--short --only synth-steps: exit 0" test $? -eq 0
rec="$work/short/synth-steps.v6.jsonl.gz"
frames=$(zcat "$rec" | wc -l)
check "short steps: more than 500 frames ($frames)" test "$frames" -gt 500

# --- the controller on the short steps recording ----------------------------------------
# The x-axis sweep and the plots are not this test's subject.
printf '[report]\nsweep = false\n' >"$work/report.toml"
"$bin/c3-teleop" --config "$work/report.toml" --bus sim --input "replay:$rec" \
  --report "$work/report" --no-plots >"$work/report.out" 2>&1
rc=$?
check "report: exit 0 (no violation, no fault)" test "$rc" -eq 0
[ "$rc" -eq 0 ] || cat "$work/report.out"
json="$work/report/report.json"
check "report: report.json written" test -s "$json"
# Every field the test reads, from report.json (python3: standard library only).
read_json() {
  python3 - "$json" "$frames" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
n = int(sys.argv[2])
print("frames", r["frames"], n)
print("violations", sum(r["violations"].values()))
print("rejected", sum(r["rejections"].values()))
for arm in ("left", "right"):
    a = r[arm]
    print(arm, a["frames_evaluated"], "commanded" in a and "plant" in a, a["driven_by"])
EOF
}
read_json >"$work/figures.txt" 2>&1
check "report: readable" test $? -eq 0
cat "$work/figures.txt"
check "report: every frame accepted" awk '$1 == "frames" { exit !($2 == $3) }' "$work/figures.txt"
check "report: nothing rejected" grep -qx "rejected 0" "$work/figures.txt"
check "report: 0 violations" grep -qx "violations 0" "$work/figures.txt"
for arm in left right; do
  check "report: $arm arm evaluated on > 400 frames, with figures" \
    awk -v arm="$arm" '$1 == arm { exit !($2 > 400 && $3 == "True") }' "$work/figures.txt"
done
check "report: mirror mode, right hand drives the left arm" \
  grep -qx "left [0-9]* True right hand" "$work/figures.txt"

exit "$fail"
