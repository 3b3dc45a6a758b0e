#!/usr/bin/env python3
"""Checks the c3-kin command line tool: the fk and ik commands, both frames, the exit codes.

Usage: c3_kin_cli_test.py <path to c3-kin>
"""
import json
import math
import subprocess
import sys

EXE = sys.argv[1]
failures = []


def run(*args):
    p = subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, check=False)
    return p.returncode, p.stdout, p.stderr


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def close(a, b, tol):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


# fk at Epson zero: the flange at (415, 0, 570) mm (C3.md).
rc, out, _ = run("fk", 0, 0, 0, 0, 0, 0)
check(rc == 0, "fk exit 0")
d = json.loads(out)
check(close(d["flange"]["position_mm"], [415, 0, 570], 1e-9), "fk zero position")
check(d["singularity"]["wrist"] < 1e-12, "Epson zero is wrist-singular")
check(len(d["flange"]["rotation"]) == 3 and len(d["flange"]["euler_xyz_deg"]) == 3, "fk fields")

# fk -> ik round trip, base frame and world frame, negative numbers as positionals.
q = [-10, -20, 30, -40, 50, -60]
for frame in ([], ["--world", "--arm", "left"], ["--world", "--arm", "right"]):
    rc, out, _ = run("fk", *q, *frame)
    check(rc == 0, f"fk {frame} exit 0")
    f = json.loads(out)["flange"]
    pose = f["position_mm"] + f["euler_xyz_deg"]
    rc, out, _ = run("ik", *pose, "--seed", *q, *frame)
    check(rc == 0, f"ik {frame} exit 0")
    d = json.loads(out)
    check(d["status"] == "ok", f"ik {frame} status")
    check(any(close(s["q_deg"], q, 1e-6) for s in d["solutions"]), f"ik {frame} finds q")
    check(close(d["selected"]["q_deg"], q, 1e-6), f"ik {frame} selects the seed's branch")
    check(all(s["branch"]["shoulder"] in ("front", "back") for s in d["solutions"]), "branch")

# Unreachable: JSON with the status, exit 3.
rc, out, _ = run("ik", 2000, 0, 0, 0, 0, 0)
check(rc == 3, "unreachable exit 3")
d = json.loads(out)
check(d["status"] == "unreachable" and d["selected"] is None, "unreachable json")

# Bad arguments: a message on stderr, exit 1, nothing on stdout.
for bad in (["fk", 1, 2, 3], ["fk", 1, 2, 3, 4, 5, "x"], ["ik", 1, 2, 3, 4, 5, 6, "--seed", 1],
            ["fk", 0, 0, 0, 0, 0, 0, "--world"], ["fk", 0, 0, 0, 0, 0, 0, "--arm", "left"],
            ["fk", 0, 0, 0, 0, 0, "nan"], ["ik", 0, 0, 0, 0, 0, 0, "--duration", 0], [],
            ["fk", 0, 0, 0, 0, 0, 0, "--world", "--arm", "middle"]):
    rc, out, err = run(*bad)
    check(rc == 1 and out == "" and err != "", f"bad args {bad}: rc={rc}")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("c3-kin CLI: all checks passed")
