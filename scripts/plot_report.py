#!/usr/bin/python3
"""Plots of a c3-teleop report (a simulation or a recorded session), after the seed's
Chapter 5 figures.

Usage: /usr/bin/python3 scripts/plot_report.py REPORT_DIR [PLANT]

PLANT names the plant series in the legends: "simulated servo" (the default) or, for a
live session (c3-teleop --analyse), "measured".

Reads the CSV files c3-teleop writes into REPORT_DIR (schemas in docs/operator.md):
  frames_<arm>.csv  one row per tracker frame: desired, commanded and plant pose, IK target
  ticks_<arm>.csv   the commanded and plant trajectory, decimated to 1 kHz
  bode.csv          the x-axis frequency response from the sine-sweep run
and writes PNGs next to them. Needs Debian's python3-matplotlib (hence /usr/bin/python3).
"""
import csv
import math
import os
import stat
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


# The folder may be a session folder from someone else (ADR 0108): a CSV is read only if
# it is a regular file of bounded size (a symlink, FIFO or device there is refused), and a
# figure replaces what had its name (written beside it, then renamed) instead of writing
# through a symlink planted there.
MAX_CSV_BYTES = 1 << 30


def read_csv(path):
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_CSV_BYTES:
        os.close(fd)
        raise OSError(f"{path}: not a regular file of at most {MAX_CSV_BYTES} bytes")
    os.set_blocking(fd, True)
    with os.fdopen(fd, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {}
    for r in rows:
        for k, v in r.items():
            cols.setdefault(k, []).append(float(v) if v not in ("", None) else math.nan)
    return cols


def save(fig, out):
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(out) or ".", prefix=".plot-", suffix=".png")
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=110)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise


def unwrap_deg(values):
    """Removes the +-180 deg jumps of an angle series (Euler angles wrap)."""
    return list(np.degrees(np.unwrap(np.radians(np.asarray(values, dtype=float)))))


def follow(ref_t, ref, t, values):
    """Unwraps `values` and shifts it by the multiple of 360 deg that puts its start
    next to the reference series at the same time, so both curves share one branch."""
    v = unwrap_deg(values)
    if not v or not ref:
        return v
    r0 = float(np.interp(t[0], ref_t, ref))
    k = round((r0 - v[0]) / 360.0)
    return [x + 360.0 * k for x in v]


def plot_series(fr, tk, arm, keys, labels, unit, title, out, angles=False):
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 2.4 * len(keys)), sharex=True)
    if len(keys) == 1:
        axes = [axes]
    for ax, key, label in zip(axes, keys, labels):
        des = fr["des_" + key]
        cmd = tk["cmd_" + key]
        plant = tk.get("plant_" + key)
        if angles:
            des = unwrap_deg(des)
            cmd = follow(fr["t_s"], des, tk["t_s"], cmd)
            if plant is not None:
                plant = follow(fr["t_s"], des, tk["t_s"], plant)
        ax.plot(fr["t_s"], des, ".", ms=3, color="tab:blue", label="desired (per frame)")
        ax.plot(tk["t_s"], cmd, "-", lw=1.0, color="tab:red", label="commanded")
        if plant is not None:
            ax.plot(tk["t_s"], plant, "-", lw=0.8, color="tab:green", alpha=0.8,
                    label=f"plant ({PLANT})")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: {arm} arm")
    fig.tight_layout()
    save(fig, out)
    plt.close(fig)


def plot_joints(fr, tk, arm, out):
    fig, axes = plt.subplots(6, 1, figsize=(10, 13), sharex=True)
    for j in range(6):
        ax = axes[j]
        ax.plot(fr["t_s"], fr[f"ik_q{j+1}_deg"], ".", ms=3, color="tab:blue", label="IK target")
        ax.plot(tk["t_s"], tk[f"q_cmd{j+1}_deg"], "-", lw=1.0, color="tab:red", label="commanded")
        ax.plot(tk["t_s"], tk[f"q_act{j+1}_deg"], "-", lw=0.8, color="tab:green", alpha=0.8,
                label="plant")
        ax.set_ylabel(f"J{j+1} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Joints, desired vs commanded (seed Fig. 5.9-5.14): {arm} arm")
    fig.tight_layout()
    save(fig, out)
    plt.close(fig)


def plot_latency(fr, arm, out):
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ticks = [v / 0.1 for v in fr["latency_ms"]]  # 1 tick = 100 us
    ax.plot(range(len(ticks)), ticks, "-", lw=0.8)
    ax.set_xlabel("tracker frame")
    ax.set_ylabel("latency [RT ticks of 100 us]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"Input-to-output delay per frame (seed Fig. 5.1): {arm} arm")
    fig.tight_layout()
    save(fig, out)
    plt.close(fig)


def plot_bode(bd, out):
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for kind, color in (("cmd", "tab:red"), ("plant", "tab:green")):
        if f"gain_{kind}" not in bd:
            continue
        db = [20 * math.log10(g) if g > 0 else math.nan for g in bd[f"gain_{kind}"]]
        a1.semilogx(bd["omega_rad_s"], db, "o-", ms=3, color=color,
                    label="commanded" if kind == "cmd" else "plant")
        a2.semilogx(bd["omega_rad_s"], bd[f"phase_{kind}_deg"], "o-", ms=3, color=color)
    a1.axhline(-3.0, color="k", lw=0.8, ls="--")
    a1.set_ylabel("gain [dB]")
    a1.legend(fontsize=8)
    a1.grid(True, which="both", alpha=0.3)
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [rad/s]")
    a2.grid(True, which="both", alpha=0.3)
    fig.suptitle("x-axis frequency response, desired -> commanded / plant (seed Fig. 5.15)")
    fig.tight_layout()
    save(fig, out)
    plt.close(fig)


PLANT = "simulated servo"


def main():
    global PLANT
    if len(sys.argv) not in (2, 3):
        print(__doc__)
        return 1
    d = sys.argv[1]
    if len(sys.argv) == 3:
        PLANT = sys.argv[2]
    made = []
    for arm in ("left", "right"):
        fpath = os.path.join(d, f"frames_{arm}.csv")
        tpath = os.path.join(d, f"ticks_{arm}.csv")
        if not (os.path.lexists(fpath) and os.path.lexists(tpath)):
            continue
        fr, tk = read_csv(fpath), read_csv(tpath)
        if not fr.get("t_s"):
            continue
        out = os.path.join(d, f"fig5_1_latency_{arm}.png")
        plot_latency(fr, arm, out)
        made.append(out)
        out = os.path.join(d, f"fig5_2_5_position_{arm}.png")
        plot_series(fr, tk, arm, ["x_mm", "y_mm", "z_mm"], ["x", "y", "z"], "mm",
                    "Position, desired vs obtained (seed Fig. 5.2-5.5)", out)
        made.append(out)
        out = os.path.join(d, f"fig5_6_8_orientation_{arm}.png")
        plot_series(fr, tk, arm, ["roll_deg", "pitch_deg", "yaw_deg"], ["roll", "pitch", "yaw"],
                    "deg", "Orientation, desired vs obtained (seed Fig. 5.6-5.8)", out, angles=True)
        made.append(out)
        out = os.path.join(d, f"fig5_9_14_joints_{arm}.png")
        plot_joints(fr, tk, arm, out)
        made.append(out)
    bpath = os.path.join(d, "bode.csv")
    if os.path.lexists(bpath):
        out = os.path.join(d, "fig5_15_bode.png")
        plot_bode(read_csv(bpath), out)
        made.append(out)
    for m in made:
        print(m)
    return 0 if made else 2


if __name__ == "__main__":
    sys.exit(main())
