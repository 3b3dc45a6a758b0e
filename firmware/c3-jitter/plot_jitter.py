#!/usr/bin/python3
"""Plot latency histograms in cyclictest --histogram format (one or more files).

usage: c3-jitter-plot.py OUT.png LABEL=FILE [LABEL=FILE ...] [--title TITLE]

Each FILE holds lines "NNNNNN CCCCCC[\tCCCCCC...]" (bucket in us, count per thread) and
'#' comment lines, as cyclictest --histfile and c3-jitter --histfile write them. The first
count column is plotted. Needs /usr/bin/python3 with matplotlib (Debian python3-matplotlib).
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_hist(path):
    xs, ys = [], []
    with open(path, encoding="ascii") as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            xs.append(int(parts[0]))
            ys.append(int(parts[1]))
    return xs, ys


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    out = argv[1]
    title = "wake-up latency"
    series = []
    args = argv[2:]
    i = 0
    while i < len(args):
        if args[i] == "--title" and i + 1 < len(args):
            title = args[i + 1]
            i += 2
            continue
        label, _, path = args[i].partition("=")
        series.append((label, path or label))
        i += 1
    fig, ax = plt.subplots(figsize=(9, 5))
    for label, path in series:
        xs, ys = read_hist(path)
        last = max((x for x, y in zip(xs, ys) if y > 0), default=0)
        xs2 = [x for x in xs if x <= last + 2]
        ys2 = ys[: len(xs2)]
        ax.step(xs2, [max(y, 0.5) for y in ys2], where="post", label=label)
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.8)
    ax.set_xlabel("latency (us, 1 us buckets)")
    ax.set_ylabel("cycles")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
