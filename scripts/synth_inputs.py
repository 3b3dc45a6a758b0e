#!/usr/bin/env python3
"""Synthetic Leap Motion v6 recordings for the simulation report (issue 11, item 5).

Writes `.v6.jsonl.gz` files in the format `replay:FILE` reads (docs/inputs.md, "Leap
Motion service, WebSocket protocol v6"): one frame per line with `id`, `timestamp` (us)
and `hands`, each hand with `id`, `type`, `palmPosition`, `palmVelocity`, `palmNormal`,
`direction`, `confidence`, `grabStrength`, `pinchStrength` (plus a few fields the parser
ignores, as the service sends them). Every hand starts still at its home pose for
LEAD_S so that the clutch engages (ik.confirm_frames frames slower than
ik.confirm_max_speed_mm_s) and captures it as the reference; every motion is relative to
that home pose and returns to it, with a hold between motions.

Files (default --out build/synth):
  synth-steps    right hand: position steps in x, y, z of 10, 30, 60 mm;
                 left hand: orientation steps in roll, pitch, yaw of 5, 15, 25 deg
  synth-circles  both hands: circles of radius 40 mm in the xy, yz and xz planes at
                 0.5, 1 and 2 turns/s (2 turns each; the left hand mirrored in x)
  synth-sweeps   right hand: sine sweeps in x, y, z (20 mm); left hand: in roll, pitch,
                 yaw (12 deg); each a linear chirp from 0.2 to 3 Hz over 8 s
With the default mapping.mode (mirror) the right hand drives the left arm.

Frames. Device frame, mm, as the Leap reports: +x right, +y up, +z toward the operator.
Home: palm at (+-30, 220, 0) mm (right +, left -), inside the default interaction box
[-120, 120] x [100, 340] x [-80, 80]; palm normal (0, -1, 0), direction (0, 0, -1).
Orientation: roll, pitch, yaw are rotations (right-hand rule) about the device's z, x
and y axes, applied to the home normal and direction as Ry(yaw) Rx(pitch) Rz(roll).
Yaw turns the palm about the vertical (the tool axis at capture); roll and pitch tilt
it, and stay below mapping.tilt_max_deg (30).

Steps are raised-cosine ramps of STEP_RAMP_S (50 ms): a step within one 9 ms frame would
need a palm speed above the validator's 5000 mm/s. Circles and chirps ramp their speed
or amplitude in and out the same way, so position and velocity are continuous.
palmVelocity is the time derivative of the palm position (central difference).

Timing: a frame every 9.05 ms (110.5 Hz) with a deterministic jitter of up to
+-JITTER_US (seeded; --jitter-us 0 for a fixed interval); frame ids count up by one.
Optional tracker noise (--noise-mm, Gaussian, seeded) on the palm position only;
0 by default. The output is deterministic: the same arguments give the same bytes.
--short keeps the largest amplitude and fastest speed of each motion only, and shortens the
sweeps to 4 s (for tests).

Python standard library only.
"""

import argparse
import gzip
import json
import math
import os
import random
import sys

PERIOD_US = 9050
JITTER_US = 150
SEED = 11
LEAD_S = 1.0  # still hand before the first motion: the clutch engages in 5 frames
HOLD_S = 0.5  # still between motions, and after the last
STEP_RAMP_S = 0.05
RAMP_S = 0.3  # speed ramp of circles, amplitude taper of chirps
T0_US = 5_400_000_000  # service clock at the first frame (us), as in a running service
ID0 = 300_000
HOME = {"right": (30.0, 220.0, 0.0), "left": (-30.0, 220.0, 0.0)}
TRACK_ID = {"right": 21, "left": 12}
BOX = ((-120.0, 120.0), (100.0, 340.0), (-80.0, 80.0))
TILT_MAX_DEG = 30.0
AXES = "xyz"
ANGLES = ("roll", "pitch", "yaw")


def smooth(u):
    """Raised cosine from 0 (u <= 0) to 1 (u >= 1)."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * u))


class Motion:
    """A piece of a hand's path: offset(t) -> (dpos mm [3], angles rad [3]), 0 <= t <= dur."""

    def __init__(self, name, dur, fn):
        self.name = name
        self.dur = dur
        self.fn = fn


def hold(dur):
    return Motion("hold", dur, lambda t: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


def unit(axis, value):
    v = [0.0, 0.0, 0.0]
    v[axis] = value
    return tuple(v)


def step(kind, axis, amp, dwell=HOLD_S):
    """+amp, back, -amp, back; each level held `dwell` after a STEP_RAMP_S ramp."""
    seg = STEP_RAMP_S + dwell
    levels = (amp, 0.0, -amp, 0.0)

    def fn(t):
        i = min(int(t / seg), 3)
        prev = levels[i - 1] if i > 0 else 0.0
        v = prev + (levels[i] - prev) * smooth((t - i * seg) / STEP_RAMP_S)
        return (unit(axis, v), (0.0, 0.0, 0.0)) if kind == "pos" else ((0.0, 0.0, 0.0), unit(axis, v))

    unit_name = "mm" if kind == "pos" else "deg"
    shown = amp if kind == "pos" else math.degrees(amp)
    label = AXES[axis] if kind == "pos" else ANGLES[axis]
    return Motion("step %s %g %s" % (label, shown, unit_name), 4 * seg, fn)


def circle(plane, radius, turns_per_s, turns, sign_x):
    """`turns` turns in `plane` (two axis indices) starting and ending at home: the centre
    is `radius` from home along the plane's first axis (outwards for x, down or away from
    the operator for y and z)."""
    a, b = plane
    w = 2.0 * math.pi * turns_per_s
    total = 2.0 * math.pi * turns
    # Angular speed: raised-cosine ramp up over RAMP_S, constant, ramp down over RAMP_S;
    # each ramp turns through w * RAMP_S / 2.
    t_const = total / w - RAMP_S
    dur = 2.0 * RAMP_S + t_const
    s_a = sign_x if a == 0 else -1.0  # centre outwards in x (the hands never cross), else below/behind

    def phase(t):
        if t < RAMP_S:
            return w * (t / 2.0 - RAMP_S / (2.0 * math.pi) * math.sin(math.pi * t / RAMP_S))
        if t < RAMP_S + t_const:
            return w * RAMP_S / 2.0 + w * (t - RAMP_S)
        r = dur - t
        return total - w * (r / 2.0 - RAMP_S / (2.0 * math.pi) * math.sin(math.pi * r / RAMP_S))

    def fn(t):
        p = phase(min(max(t, 0.0), dur))
        d = [0.0, 0.0, 0.0]
        # Start at home: centre = home + s_a * radius along a.
        d[a] = s_a * radius * (1.0 - math.cos(p))
        d[b] = radius * math.sin(p) * (sign_x if b == 0 else 1.0)
        return tuple(d), (0.0, 0.0, 0.0)

    name = "circle %s%s r%g mm %g turn/s" % (AXES[a], AXES[b], radius, turns_per_s)
    return Motion(name, dur, fn)


def chirp(kind, axis, amp, f0, f1, dur):
    """amp * taper(t) * sin(2 pi (f0 t + (f1 - f0) t^2 / (2 dur))): a linear chirp."""
    k = (f1 - f0) / dur

    def fn(t):
        env = smooth(t / RAMP_S) * smooth((dur - t) / RAMP_S)
        v = amp * env * math.sin(2.0 * math.pi * (f0 * t + 0.5 * k * t * t))
        return (unit(axis, v), (0.0, 0.0, 0.0)) if kind == "pos" else ((0.0, 0.0, 0.0), unit(axis, v))

    label = AXES[axis] if kind == "pos" else ANGLES[axis]
    shown = amp if kind == "pos" else math.degrees(amp)
    return Motion("sweep %s %g %s %g-%g Hz" % (label, shown, "mm" if kind == "pos" else "deg", f0, f1),
                  dur, fn)


def interleave(motions):
    out = [hold(LEAD_S)]
    for m in motions:
        out.append(m)
        out.append(hold(HOLD_S))
    return out


def programs(short):
    """name -> {hand type: [Motion]} (each list starts with the engaging lead-in)."""
    pos_amps = (10.0, 30.0, 60.0)
    ang_amps = (5.0, 15.0, 25.0)
    speeds = (0.5, 1.0, 2.0)
    if short:
        pos_amps, ang_amps, speeds = pos_amps[-1:], ang_amps[-1:], speeds[-1:]
    steps_r = [step("pos", ax, a) for ax in range(3) for a in pos_amps]
    steps_l = [step("ang", ax, math.radians(a)) for ax in (0, 1, 2) for a in ang_amps]
    planes = ((0, 1), (1, 2), (0, 2))  # xy, yz, xz
    circ = {
        hand: [circle(pl, 40.0, s, 2, 1.0 if hand == "right" else -1.0) for pl in planes for s in speeds]
        for hand in ("right", "left")
    }
    sweep_dur = 4.0 if short else 8.0
    sw_r = [chirp("pos", ax, 20.0, 0.2, 3.0, sweep_dur) for ax in range(3)]
    sw_l = [chirp("ang", ax, math.radians(12.0), 0.2, 3.0, sweep_dur) for ax in range(3)]
    return {
        "synth-steps": {"right": interleave(steps_r), "left": interleave(steps_l)},
        "synth-circles": {h: interleave(m) for h, m in circ.items()},
        "synth-sweeps": {"right": interleave(sw_r), "left": interleave(sw_l)},
    }


def rot(angles):
    """Ry(yaw) Rx(pitch) Rz(roll) as a function on vectors."""
    roll, pitch, yaw = angles

    def apply(v):
        x, y, z = v
        c, s = math.cos(roll), math.sin(roll)
        x, y = c * x - s * y, s * x + c * y
        c, s = math.cos(pitch), math.sin(pitch)
        y, z = c * y - s * z, s * y + c * z
        c, s = math.cos(yaw), math.sin(yaw)
        x, z = c * x + s * z, -s * x + c * z
        return (x, y, z)

    return apply


class Path:
    """A hand's motions laid end to end; pose(t) and the velocity by central difference."""

    def __init__(self, hand, motions):
        self.hand = hand
        self.motions = motions
        self.starts = []
        t = 0.0
        for m in motions:
            self.starts.append(t)
            t += m.dur
        self.dur = t

    def offset(self, t):
        t = min(max(t, 0.0), self.dur)
        for m, t0 in zip(self.motions, self.starts):
            if t <= t0 + m.dur:
                return m.fn(t - t0)
        return self.motions[-1].fn(self.motions[-1].dur)

    def position(self, t):
        d, _ = self.offset(t)
        return tuple(h + e for h, e in zip(HOME[self.hand], d))

    def velocity(self, t, h=1e-4):
        a, b = self.position(t - h), self.position(t + h)
        return tuple((q - p) / (2.0 * h) for p, q in zip(a, b))

    def orientation(self, t):
        _, ang = self.offset(t)
        r = rot(ang)
        return r((0.0, -1.0, 0.0)), r((0.0, 0.0, -1.0))


def r4(v):
    return [round(x, 4) for x in v]


def r6(v):
    return [round(x, 6) for x in v]


def hand_json(path, t, noise):
    pos = path.position(t)
    if noise is not None:
        pos = tuple(p + noise() for p in pos)
    n, d = path.orientation(t)
    return {
        "confidence": 1,
        "direction": r6(d),
        "grabStrength": 0,
        "id": TRACK_ID[path.hand],
        "palmNormal": r6(n),
        "palmPosition": r4(pos),
        "palmVelocity": r4(path.velocity(t)),
        "pinchStrength": 0,
        "stabilizedPalmPosition": r4(pos),
        "timeVisible": round(t, 6),
        "type": path.hand,
    }


def frames(program, jitter_us, noise_mm, seed):
    paths = [Path(h, program[h]) for h in ("left", "right") if h in program]
    dur = max(p.dur for p in paths)
    rng = random.Random(seed)
    noise = (lambda: rng.gauss(0.0, noise_mm)) if noise_mm > 0.0 else None
    ts = T0_US
    fid = ID0
    t_us = 0
    prev = PERIOD_US
    while t_us <= dur * 1e6:
        t = t_us / 1e6
        hands = [hand_json(p, t, noise) for p in paths if t <= p.dur]
        yield {
            "currentFrameRate": round(1e6 / prev, 3),
            "gestures": [],
            "hands": hands,
            "id": fid,
            "interactionBox": {"center": [0, 200, 0], "size": [235.247, 235.247, 147.751]},
            "timestamp": ts + t_us,
        }
        prev = PERIOD_US + (rng.randint(-jitter_us, jitter_us) if jitter_us > 0 else 0)
        t_us += prev
        fid += 1


def check(program):
    """Every home + offset inside the interaction box, every tilt below the cone."""
    for hand, motions in program.items():
        p = Path(hand, motions)
        n = int(p.dur / 0.005) + 1
        for i in range(n):
            t = i * 0.005
            pos = p.position(t)
            for k in range(3):
                if not BOX[k][0] <= pos[k] <= BOX[k][1]:
                    raise SystemExit("%s hand leaves the interaction box at t=%.3f: %s" % (hand, t, pos))
            normal, _ = p.orientation(t)
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, -normal[1]))))
            if tilt > TILT_MAX_DEG:
                raise SystemExit("%s hand tilts %.1f deg at t=%.3f" % (hand, tilt, t))


def write(path, program, args):
    check(program)
    count = 0
    with open(path, "wb") as raw:
        # mtime 0 and no file name in the header: the same input gives the same bytes.
        with gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as gz:
            for f in frames(program, args.jitter_us, args.noise_mm, args.seed):
                gz.write((json.dumps(f, separators=(",", ":"), sort_keys=True) + "\n").encode())
                count += 1
    return count


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="build/synth", help="output directory (default build/synth)")
    ap.add_argument("--list", action="store_true", help="list the files and their motions, write nothing")
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="write only this file (repeatable), e.g. synth-steps")
    ap.add_argument("--short", action="store_true",
                    help="the largest amplitude / fastest speed of each motion only, shorter sweeps")
    ap.add_argument("--jitter-us", type=int, default=JITTER_US,
                    help="frame interval jitter, +-us (default %d)" % JITTER_US)
    ap.add_argument("--noise-mm", type=float, default=0.0,
                    help="Gaussian tracker noise on the palm position, mm (default 0)")
    ap.add_argument("--seed", type=int, default=SEED, help="jitter and noise seed (default %d)" % SEED)
    args = ap.parse_args()
    if args.jitter_us < 0 or args.jitter_us > 2000 or args.noise_mm < 0.0:
        ap.error("--jitter-us must be in [0, 2000] and --noise-mm >= 0")
    progs = programs(args.short)
    unknown = [n for n in args.only if n not in progs]
    if unknown:
        ap.error("unknown file %s (known: %s)" % (", ".join(unknown), ", ".join(progs)))
    names = args.only or list(progs)
    if args.list:
        for name in names:
            dur = max(Path(h, m).dur for h, m in progs[name].items())
            print("%s.v6.jsonl.gz  %.2f s" % (name, dur))
            for hand, motions in sorted(progs[name].items()):
                print("  %s hand: %s" % (hand, "; ".join(m.name for m in motions if m.name != "hold")))
        return 0
    os.makedirs(args.out, exist_ok=True)
    for name in names:
        out = os.path.join(args.out, name + ".v6.jsonl.gz")
        n = write(out, progs[name], args)
        dur = max(Path(h, m).dur for h, m in progs[name].items())
        print("%s: %d frames, %.2f s" % (out, n, dur))
    return 0


if __name__ == "__main__":
    sys.exit(main())
