#!/usr/bin/env python3
"""Checks a whole operator's session (issue 10) from what c3-teleop left behind.

    check_session.py EVENTS_CSV CANDUMP_LOG [BUS_LEFT BUS_RIGHT]

EVENTS_CSV: the events CSV of the run (telemetry's -events.csv). The session, in order:
servo-on, move-home, the hands engage (Teleop; hand losses may cycle Teleop -> Stopping ->
Standby -> Teleop), grip close both, grip open left, the enabling switch released (a
controlled stop if it was in Teleop; nothing engages after it), the e-stop button (Fault
estop_input, the only fault), reset, servo-on, servo-off.

CANDUMP_LOG: the master's candump -L log; BUS_LEFT / BUS_RIGHT name the left and right
arm's buses in it (default can0 can1; the qemu test has vcan0 vcan1). Per drive (nodes 1..6
on each bus): the controlwords of its RPDO1 and the statuswords of its TPDO1, in order;
the safety I/O node (id 20, on the left bus): its inputs (TPDO1) and outputs (RPDO1: lamps
and valves). Exits 1 with what is wrong.
"""
import csv
import re
import sys


def check_events(path):
    rows = list(csv.DictReader(open(path)))
    seq = " ".join(f"{r['limit']}>{r['value']}" for r in rows if r["kind"] == "state_change")
    cycle = "Teleop>Stopping Stopping>Standby Standby>Teleop "
    want = (r"^ServoOff>Standby Standby>Teleop (" + cycle + r")*"
            r"(Teleop>Stopping )?(Stopping>Standby )?Standby>Fault Fault>ServoOff "
            r"ServoOff>Standby Standby>ServoOff$")
    problems = []
    if not re.match(want, seq):
        problems.append(f"state sequence: {seq}")
    released = [float(r["t_s"]) for r in rows
                if r["kind"] == "safety_input" and r["value"] == "enable_released"]
    changes = [(float(r["t_s"]), r["value"]) for r in rows if r["kind"] == "state_change"]
    if len(released) != 1:
        problems.append(f"enable_released events: {released}")
    else:
        before = [v for t, v in changes if t <= released[0]]
        after = [v for t, v in changes if t > released[0]]
        if "Teleop" in after:
            problems.append(f"engaged with the switch released: {after}")
        if before and before[-1] == "Teleop" and after[:2] != ["Stopping", "Standby"]:
            problems.append(f"the switch released in Teleop, then {after}")
    grips = [(r["arm"], r["value"], r["limit"]) for r in rows if r["kind"] == "grip"]
    if grips[:3] != [("left", "closed", "command"), ("right", "closed", "command"),
                     ("left", "open", "command")]:
        problems.append(f"grip events: {grips}")
    faults = [r["value"] for r in rows if r["kind"] == "fault"]
    if faults != ["estop_input"]:
        problems.append(f"faults: {faults}")
    return problems


def in_order(seq, want):
    it = iter(seq)
    return all(any(x == w for x in it) for w in want)


def check_traffic(path, buses):
    frames = []
    for line in open(path):
        m = re.match(r"\((\d+\.\d+)\) (v?can\d) ([0-9A-F]{3})#([0-9A-F]*)$", line.strip())
        if not m:
            return [f"not a candump -L line: {line!r}"]
        frames.append((m[2], int(m[3], 16), bytes.fromhex(m[4])))

    def series(bus, cob, value):
        out = []
        for b, c, d in frames:
            if b == bus and c == cob and d:
                v = value(d)
                if not out or out[-1] != v:
                    out.append(v)
        return out

    word = lambda d: d[0] | d[1] << 8
    problems = []
    for bus in buses:
        for node in range(1, 7):
            rpdo = series(bus, 0x200 + node, word)
            # enable (0x0F), the e-stop's quick stop (0x02) then disable voltage (0x00) at
            # standstill, enabled again after the reset (no drive faulted: no fault reset),
            # then the normal disable (0x07 -> 0x06).
            if not in_order(rpdo, [0x06, 0x07, 0x0F, 0x02, 0x00, 0x06, 0x07, 0x0F, 0x07, 0x06]):
                problems.append(f"{bus} node {node} controlwords {[hex(x) for x in rpdo]}")
            sw = series(bus, 0x180 + node, lambda d: word(d) & 0x6F)
            # operation enabled (0x27), quick stop active (0x07), switch on disabled (0x40),
            # operation enabled again.
            if not in_order(sw, [0x27, 0x07, 0x40, 0x27]):
                problems.append(f"{bus} node {node} statuswords {[hex(x) for x in sw]}")
    # The I/O node (id 20): inputs healthy 0x17, the switch released 0x13, the e-stop
    # pressed too 0x10, released 0x13; outputs: servo lamp 0x01, teleop 0x03, both valves
    # 0x1B, the left one open 0x13, Standby 0x11, the fault lamp with the right valve 0x14,
    # ServoOff 0x10, Standby 0x11, ServoOff 0x10.
    inputs = series(buses[0], 0x194, lambda d: d[0])
    if not in_order(inputs, [0x17, 0x13, 0x10, 0x13]):
        problems.append(f"I/O node inputs {[hex(x) for x in inputs]}")
    outputs = series(buses[0], 0x214, lambda d: d[0])
    if not in_order(outputs, [0x01, 0x03, 0x1B, 0x13, 0x11, 0x14, 0x10, 0x11, 0x10]):
        problems.append(f"I/O node outputs {[hex(x) for x in outputs]}")
    return problems, len(frames)


def main():
    if len(sys.argv) not in (3, 5):
        sys.exit(__doc__)
    buses = sys.argv[3:5] if len(sys.argv) == 5 else ["can0", "can1"]
    problems = check_events(sys.argv[1])
    traffic, n = check_traffic(sys.argv[2], buses)
    problems += traffic
    if problems:
        print("\n".join(problems))
        sys.exit(1)
    print(f"session: states, grips, faults and {n} frames of CiA 402 / 401 traffic as expected")


if __name__ == "__main__":
    main()
