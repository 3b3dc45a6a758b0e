#!/usr/bin/python3
"""Checks the CiA 402 stop sequences in a candump -L log of the CANopen master.

  check_cia402_stop.py LOG [--estop] [--min-quick-stops N]

Per drive (interface + node id; RPDO1 0x200+id = controlword + target, TPDO1 0x180+id =
statusword + position):
  - every quick stop (0x0002) is followed by disable voltage (0x0000), never by 0x0007 or
    0x0006, and 0x0000 comes only once the drive reported quick stop active at standstill
    (two positions within --max-step counts) or switch on disabled (0x605A);
  - --estop: the drive's last enable (0x000F) ends 0x000F -> 0x0002 -> 0x0000;
  - --min-quick-stops N: at least N drives were quick-stopped.
Prints one line per drive and exits 1 on any violation (issue 15 item 2).
"""
import argparse
import re
import sys

LINE = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-F]{3})#([0-9A-F]*)$")
QS, DV, EN, DO, SD = 0x0002, 0x0000, 0x000F, 0x0007, 0x0006


def state(sw):
    if sw & 0x4F == 0x40:
        return "sod"
    if sw & 0x6F == 0x07:
        return "qsa"
    if sw & 0x6F == 0x27:
        return "oe"
    if sw & 0x4F in (0x08, 0x0F):
        return "fault"
    return "other"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("log")
    ap.add_argument("--estop", action="store_true")
    ap.add_argument("--min-quick-stops", type=int, default=0)
    ap.add_argument("--max-step", type=int, default=600,
                    help="standstill: counts between two samples (0.01 rad/s x 25 ms at "
                         "17 bit x gear 100 is 520)")
    a = ap.parse_args()
    drives = {}
    for line in open(a.log):
        m = LINE.match(line.strip())
        if not m:
            continue
        can_id = int(m.group(3), 16)
        data = bytes.fromhex(m.group(4))
        fn, node = can_id & ~0x7F, can_id & 0x7F
        if node == 0 or fn not in (0x180, 0x200) or len(data) < 6:
            continue
        d = drives.setdefault(f"{m.group(2)}/{node}", {
            "cw": None, "sw": 0, "pos": None, "prev": None, "in_qs": False, "qsa_seen": False,
            "quick_stops": 0, "errors": [], "since_enable": [], "enabled": False})
        word = data[0] | data[1] << 8
        pos = int.from_bytes(data[2:6], "little", signed=True)
        if fn == 0x180:
            d["sw"], d["prev"], d["pos"] = word, d["pos"], pos
            if d["in_qs"] and state(word) == "qsa":
                d["qsa_seen"] = True
            continue
        if word == d["cw"]:
            continue
        t = m.group(1)
        if word == EN:
            d["enabled"], d["since_enable"] = True, []
        elif d["enabled"]:
            d["since_enable"].append(word)
        if d["in_qs"]:
            if word in (DO, SD):
                d["errors"].append(f"{t}: 0x{word:04X} after quick stop (a normal disable)")
            elif word == DV:
                st = state(d["sw"])
                still = (d["prev"] is not None and d["pos"] is not None
                         and abs(d["pos"] - d["prev"]) <= a.max_step)
                if not (st == "sod" or (st == "qsa" and still) or st == "fault"):
                    d["errors"].append(f"{t}: 0x0000 while the drive moved ({st}, step "
                                       f"{None if d['prev'] is None else d['pos'] - d['prev']})")
                elif st != "fault" and st != "sod" and not d["qsa_seen"]:
                    d["errors"].append(f"{t}: 0x0000 before quick stop active was reported")
                d["in_qs"] = False
        if word == QS and d["cw"] != QS:
            d["in_qs"], d["qsa_seen"] = True, False
            d["quick_stops"] += 1
        d["cw"] = word
    bad = 0
    stopped = 0
    for name in sorted(drives):
        d = drives[name]
        if a.estop:
            seq = d["since_enable"]
            if not d["enabled"] or seq[:2] != [QS, DV]:
                d["errors"].append("last enable did not end 0x000F -> 0x0002 -> 0x0000: "
                                   + " ".join(f"0x{w:04X}" for w in seq[:6]))
        if d["in_qs"]:
            d["errors"].append("quick stop never followed by 0x0000")
        stopped += 1 if d["quick_stops"] else 0
        print(f"cia402: {name}: {d['quick_stops']} quick stop(s), after the last enable: "
              + (" ".join(f"0x{w:04X}" for w in d["since_enable"][:6]) or "-")
              + ("" if not d["errors"] else " | " + "; ".join(d["errors"])))
        bad += len(d["errors"])
    if stopped < a.min_quick_stops:
        print(f"cia402: only {stopped} drive(s) were quick-stopped, expected >= {a.min_quick_stops}")
        bad += 1
    if not drives:
        print("cia402: no RPDO/TPDO traffic in the log")
        bad += 1
    print(f"cia402: {'OK' if bad == 0 else 'FAIL'}: {len(drives)} drives, {stopped} quick-stopped, "
          f"{bad} violation(s)")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
