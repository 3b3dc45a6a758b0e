#!/usr/bin/env bash
# Does a non-RT client of the controller change RT timing? The live controller
# (c3-teleop --bus sim, the deployed 100 us period, a looping replay, servo on) runs ROUNDS
# times without and ROUNDS times with WHAT, alternating, each run DURATION seconds with
# c3-jitter beside it on the same host (on CPU 0; the RT task of c3-teleop is on live.cpu,
# 1 by default). WHAT:
#   dds  the DDS bridge on, and a subscriber (the DDS test's dds_probe) taking every topic;
#   ui   the operator page on, and two headless Chromium browsers showing it (3D view,
#        maps, charts) for the whole run.
# Prints, per run, the RT task's own timing from `c3-ctl status` (wake-up latency mean and
# max, step time mean, slips), c3-jitter's wake-up latency (p99, max) and what the client
# got, then the medians per mode.
#
# Usage: scripts/timing_side_by_side.sh WHAT [BIN_DIR] [ROUNDS] [DURATION_S]
#   BIN_DIR    c3-teleop, c3-ctl and c3-jitter (and dds_probe) (default build/release/bin)
# Run as root for SCHED_FIFO (the figures are meaningless without it). docs/dds.md and
# docs/operator.md have the figures of a run.
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:?usage: scripts/timing_side_by_side.sh dds|ui [BIN_DIR] [ROUNDS] [DURATION_S]}
bin=${2:-build/release/bin}
rounds=${3:-3}
duration=${4:-20}
probe=$bin/dds_probe
case "$what" in
  dds | ui) ;;
  *) echo "timing_side_by_side.sh: WHAT is dds or ui, not '$what'" >&2; exit 2 ;;
esac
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
if [ "$what" = dds ]; then
  printf '%s[ui]\nenabled = false\n' "$base" >"$tmp/off.toml"
  printf '%s[ui]\nenabled = false\n[dds]\nenabled = true\ndomain_id = 42\n' "$base" >"$tmp/on.toml"
else
  printf '%s[ui]\nenabled = false\n' "$base" >"$tmp/off.toml"
  printf '%s[ui]\nlisten = "127.0.0.1:0"\n' "$base" >"$tmp/on.toml"
fi

# The client of a "with" run, started beside c3-teleop; its pids in $tmp/clients-N.
start_clients() {  # N OUT
  local n=$1 out=$2
  if [ "$what" = dds ]; then
    mkdir -p "$tmp/probe-$n"
    "$probe" listen "$tmp/probe-$n" --duration $((duration + 10)) --domain 42 >/dev/null 2>&1 &
    echo $! >"$tmp/clients-$n"
    return
  fi
  local url="" i
  for i in $(seq 300); do  # the page's address, once c3-teleop has printed it
    url=$(grep -o 'operator page http://[0-9.:]*/' "$out" | cut -d' ' -f3 || true)
    [ -n "$url" ] && break
    sleep 0.1
  done
  : >"$tmp/clients-$n"
  if [ -z "$url" ]; then
    echo "timing_side_by_side.sh: c3-teleop printed no page address:" >&2
    cat "$out" >&2
    return 1
  fi
  for b in 1 2; do
    chromium --headless=new --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader \
      --disable-dev-shm-usage --no-first-run --mute-audio \
      --user-data-dir="$tmp/browser-$n-$b" --window-size=1400,1800 "$url" >/dev/null 2>&1 &
    echo $! >>"$tmp/clients-$n"
  done
  echo "$url" >"$tmp/url-$n"
}

# What the client got: joint_states messages, or the pages the server counted open.
client_figure() {  # N
  local n=$1
  if [ "$what" = dds ]; then
    local p="$tmp/probe-$n/joint_states.csv"
    [ -f "$p" ] && echo "joint_states_received=$(($(wc -l <"$p") - 1))" || echo "joint_states_received=0"
  else
    /usr/bin/python3 - "$(cat "$tmp/url-$n")" <<'PY'
import base64, json, os, socket, struct, sys
host, port = sys.argv[1].split("/")[2].split(":")
s = socket.create_connection((host, int(port)), timeout=5)
s.sendall(f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
          f"Sec-WebSocket-Key: {base64.b64encode(os.urandom(16)).decode()}\r\n"
          "Sec-WebSocket-Version: 13\r\n\r\n".encode())
buf = b""
def take(n):
    global buf
    while len(buf) < n:
        buf += s.recv(65536)
    out, buf = buf[:n], buf[n:]
    return out
while b"\r\n\r\n" not in buf:
    buf += s.recv(4096)
buf = buf.split(b"\r\n\r\n", 1)[1]
message = b""
while True:  # messages (fragments joined) until a status frame: its server counters
    b0, b1 = take(2)
    n = b1 & 0x7F
    n = struct.unpack(">H", take(2))[0] if n == 126 else struct.unpack(">Q", take(8))[0] if n == 127 else n
    message += take(n)
    if b0 & 0x80:
        m = json.loads(message)
        message = b""
        if "server" in m:  # the pages open besides this one
            print(f"pages_open={m['server']['pages'] - 1} frames_dropped={m['server']['frames_dropped']}")
            break
PY
  fi
}
rec=data/three-claps.v6.jsonl.gz

run() {  # run MODE N -> one line of figures
  local mode=$1 n=$2 sock="$tmp/$1-$2.sock"
  "$bin/c3-teleop" --config "$tmp/$mode.toml" --bus sim --input "replay:$rec" --servo-on \
    --control-socket "$sock" --duration $((duration + 15)) >"$tmp/$mode-$n.out" 2>&1 &
  local pid=$!
  if [ "$mode" = on ]; then
    start_clients "$n" "$tmp/$mode-$n.out"
  fi
  sleep 1
  "$bin/c3-jitter" -i 100 -a 0 -D "${duration}s" -q --json "$tmp/jit-$mode-$n.json" >/dev/null 2>&1 || true
  "$bin/c3-ctl" --socket "$sock" status >"$tmp/st-$mode-$n.json"
  local got="client=none"
  if [ "$mode" = on ]; then
    got=$(client_figure "$n")
  fi
  kill -TERM "$pid" 2>/dev/null || true  # the figures are taken: a controlled stop now
  wait "$pid" || true
  if [ "$mode" = on ]; then
    kill $(cat "$tmp/clients-$n") 2>/dev/null || true
    sleep 1
  fi
  /usr/bin/python3 - "$mode" "$tmp/st-$mode-$n.json" "$tmp/jit-$mode-$n.json" "$got" <<'PY'
import json, os, sys
mode, st, jit, got = sys.argv[1:5]
t = json.load(open(st))["timing"]
j = json.load(open(jit)) if os.path.exists(jit) else {}
lat = j.get("wakeup_ns", {})
print(f"{mode:3} wake_mean_us={t['wake_mean_ns']/1e3:.1f} wake_max_us={t['wake_max_ns']/1e3:.1f} "
      f"exec_mean_us={t['exec_mean_ns']/1e3:.2f} slips={t['slips']} "
      f"jitter_p99_us={lat.get('p99', 0)/1e3:.1f} jitter_max_us={lat.get('max', 0)/1e3:.1f} {got}")
PY
}

for n in $(seq "$rounds"); do
  run off "$n" | tee -a "$tmp/all.txt"
  run on "$n" | tee -a "$tmp/all.txt"
done
/usr/bin/python3 - "$tmp/all.txt" "$what" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
def number(text):
    try:
        return float(text)
    except ValueError:
        return None
print("median over rounds:")
for mode in ("off", "on"):
    mine = [dict(kv.split("=", 1) for kv in r[1:]) for r in rows if r[0] == mode]
    keys = [k for k, v in mine[0].items() if number(v) is not None]
    vals = {k: statistics.median(number(m[k]) for m in mine) for k in keys}
    print(f"  {sys.argv[2]} {mode:3}: " + " ".join(f"{k}={v:g}" for k, v in vals.items()))
PY
