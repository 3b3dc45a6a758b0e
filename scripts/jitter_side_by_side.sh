#!/usr/bin/env bash
# Wake-up latency of cyclictest and c3-jitter with the same flags, alternated, side by side
# (issue 28 item 1: PM QoS). Each round runs cyclictest (which holds /dev/cpu_dma_latency at
# 0), c3-jitter (holds it at rt.cpu_dma_latency_us, 0 by default) and c3-jitter --laptop
# (leaves it alone), one after the other. Prints p50/p99/p99.9 in us per run and the medians
# over the rounds with the ratios to cyclictest's. As root, on an otherwise quiet machine.
#   scripts/jitter_side_by_side.sh [BIN_DIR] [ROUNDS] [SECONDS]
set -euo pipefail
bin=${1:-build/release/bin}
rounds=${2:-3}
secs=${3:-5}
flags=(-p 80 -a 1 -i 100)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for r in $(seq "$rounds"); do
  cyclictest -m "${flags[@]}" -D "${secs}s" -h 2000 --histfile="$tmp/cyc-$r.hist" -q >/dev/null
  "$bin/c3-jitter" "${flags[@]}" -D "${secs}s" --work empty --json "$tmp/c3-$r.json" -q >/dev/null || true
  "$bin/c3-jitter" "${flags[@]}" -D "${secs}s" --work empty --laptop --json "$tmp/lap-$r.json" -q >/dev/null || true
done
/usr/bin/python3 - "$tmp" "$rounds" <<'PY'
import json, statistics, sys
tmp, rounds = sys.argv[1], int(sys.argv[2])
def hist_pct(path):
    counts = []
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        f = line.split()
        counts.append((int(f[0]), int(f[1])))
    total = sum(c for _, c in counts)
    def p(q):
        acc = 0
        for us, c in counts:
            acc += c
            if acc >= q * total:
                return float(us)
        return float(counts[-1][0])
    return p(0.5), p(0.99), p(0.999)
def jit_pct(path):
    w = json.load(open(path))["wakeup_ns"]
    return w["p50"] / 1e3, w["p99"] / 1e3, w["p99.9"] / 1e3
runs = {"cyclictest": [], "c3-jitter (PM QoS 0)": [], "c3-jitter --laptop": []}
for r in range(1, rounds + 1):
    runs["cyclictest"].append(hist_pct(f"{tmp}/cyc-{r}.hist"))
    runs["c3-jitter (PM QoS 0)"].append(jit_pct(f"{tmp}/c3-{r}.json"))
    runs["c3-jitter --laptop"].append(jit_pct(f"{tmp}/lap-{r}.json"))
print("| run | p50 per round | p99 per round | p99.9 per round | median p99 | median p99.9 | p99 / cyclictest | p99.9 / cyclictest |")
print("|---|---|---|---|---|---|---|---|")
base = [statistics.median(x[i] for x in runs["cyclictest"]) for i in range(3)]
for name, xs in runs.items():
    med = [statistics.median(x[i] for x in xs) for i in range(3)]
    col = lambda i: " ".join(f"{x[i]:.0f}" for x in xs)
    print(f"| {name} | {col(0)} | {col(1)} | {col(2)} | {med[1]:.0f} | {med[2]:.0f} | "
          f"{med[1] / base[1]:.2f} | {med[2] / base[2]:.2f} |")
PY
