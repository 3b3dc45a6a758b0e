#!/usr/bin/env bash
# Does the DDS bridge change RT timing? The live controller (c3-teleop --bus sim, the
# deployed 100 us period, a looping replay, servo on) runs ROUNDS times with DDS off and
# ROUNDS times with DDS on and a subscriber taking every topic, alternating, each run
# DURATION seconds with c3-jitter beside it on the same host (on CPU 0; the RT task of
# c3-teleop is on live.cpu, 1 by default). Prints, per run, the RT
# task's own timing from `c3-ctl status` (wake-up latency mean and max, step time mean,
# slips) and c3-jitter's wake-up latency (p99, max), then the medians per mode.
#
# Usage: scripts/dds_timing.sh [BIN_DIR] [DDS_PROBE] [ROUNDS] [DURATION_S]
#   BIN_DIR    c3-teleop, c3-ctl and c3-jitter (default build/release/bin)
#   DDS_PROBE  the DDS test's subscriber (default BIN_DIR/dds_probe)
# Run as root for SCHED_FIFO (the figures are meaningless without it). docs/dds.md has the
# figures of a run.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/release/bin}
probe=${2:-$bin/dds_probe}
rounds=${3:-3}
duration=${4:-20}
tmp=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$tmp"' EXIT
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>'
# The deployed period; the slip budget is widened so that a noisy host cannot end a run
# (the slips are what is measured).
base='[rt]
slip_max_consecutive = 1000
slip_max_per_second = 100000
[input.replay]
loop = true
'
printf '%s' "$base" >"$tmp/off.toml"
printf '%s[dds]\nenabled = true\ndomain_id = 42\n' "$base" >"$tmp/on.toml"
rec=data/three-claps.v6.jsonl.gz

run() {  # run MODE N -> one line of figures
  local mode=$1 n=$2 sock="$tmp/$1-$2.sock"
  if [ "$mode" = on ]; then
    mkdir -p "$tmp/probe-$n"
    "$probe" listen "$tmp/probe-$n" --duration $((duration + 10)) --domain 42 >/dev/null 2>&1 &
  fi
  "$bin/c3-teleop" --config "$tmp/$mode.toml" --bus sim --input "replay:$rec" --servo-on \
    --control-socket "$sock" --duration $((duration + 2)) >"$tmp/$mode-$n.out" 2>&1 &
  local pid=$!
  sleep 1
  "$bin/c3-jitter" -i 100 -a 0 -D "${duration}s" -q --json "$tmp/jit-$mode-$n.json" >/dev/null 2>&1 || true
  "$bin/c3-ctl" --socket "$sock" status >"$tmp/st-$mode-$n.json"
  wait "$pid" || true
  if [ "$mode" = on ]; then
    kill %1 2>/dev/null || true
    wait 2>/dev/null || true
  fi
  /usr/bin/python3 - "$mode" "$tmp/st-$mode-$n.json" "$tmp/jit-$mode-$n.json" "$tmp/probe-$n" <<'PY'
import json, os, sys
mode, st, jit, probe = sys.argv[1:5]
t = json.load(open(st))["timing"]
j = json.load(open(jit)) if os.path.exists(jit) else {}
lat = j.get("wakeup_ns", {})
msgs = 0
p = os.path.join(probe, "joint_states.csv")
if mode == "on" and os.path.exists(p):
    msgs = sum(1 for _ in open(p)) - 1
print(f"{mode:3} wake_mean_us={t['wake_mean_ns']/1e3:.1f} wake_max_us={t['wake_max_ns']/1e3:.1f} "
      f"exec_mean_us={t['exec_mean_ns']/1e3:.2f} slips={t['slips']} "
      f"jitter_p99_us={lat.get('p99', 0)/1e3:.1f} jitter_max_us={lat.get('max', 0)/1e3:.1f} "
      f"joint_states_received={msgs}")
PY
}

for n in $(seq "$rounds"); do
  run off "$n" | tee -a "$tmp/all.txt"
  run on "$n" | tee -a "$tmp/all.txt"
done
/usr/bin/python3 - "$tmp/all.txt" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
keys = [kv.split("=")[0] for kv in rows[0][1:]]
print("median over rounds:")
for mode in ("off", "on"):
    vals = {k: statistics.median(float(kv.split("=")[1]) for r in rows if r[0] == mode
                                 for kv in r[1:] if kv.startswith(k + "="))
            for k in keys}
    print(f"  dds {mode:3}: " + " ".join(f"{k}={v:g}" for k, v in vals.items()))
PY
