#!/usr/bin/env python3
"""Checks the c3-kin command line tool: the fk and ik commands, both frames, the exit codes,
and the urdf command (--config, --params, bad files; docs/urdf.md).

Usage: c3_kin_cli_test.py <path to c3-kin>
"""
import json
import math
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

import yaml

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

# urdf: the default cell on stdout; with --config the configured one (bases moved, caps
# and radii changed), and the YAML parameters carrying the URDF's numbers.
rc, out, err = run("urdf")
check(rc == 0 and err == "", f"urdf exit 0: {err}")
robot = ET.fromstring(out)
check(robot.get("name") == "c3_cell", "urdf robot name")
joints = {j.get("name"): j for j in robot.findall("joint")}
for arm in ("left", "right"):
    for i in range(1, 7):
        check(joints.get(f"{arm}_joint_{i}") is not None
              and joints[f"{arm}_joint_{i}"].get("type") == "revolute", f"{arm}_joint_{i}")
check(joints["left_base_joint"].find("origin").get("xyz") == "0 0.3 0", "default left base")

with tempfile.TemporaryDirectory() as tmp:
    cfg = os.path.join(tmp, "teleop.toml")
    with open(cfg, "w", encoding="utf-8") as f:
        f.write("[cell]\nseparation_m = 0.9\nmount_z_m = 0.25\n"
                "[safety]\ncapsule_radius_m = [0.1, 0.09, 0.07, 0.06, 0.05, 0.04]\n"
                "velocity_fraction = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n")
    urdf_path = os.path.join(tmp, "c3_cell.urdf")
    yaml_path = os.path.join(tmp, "c3_cell.yaml")
    rc, out, err = run("urdf", "--config", cfg, "-o", urdf_path, "--params", yaml_path)
    check(rc == 0 and out == "" and err == "", f"urdf --config exit 0: {err}")
    robot = ET.parse(urdf_path).getroot()
    joints = {j.get("name"): j for j in robot.findall("joint")}
    check(joints["left_base_joint"].find("origin").get("xyz") == "0 0.45 0.25", "left base moved")
    check(joints["right_base_joint"].find("origin").get("xyz") == "0 -0.45 0.25", "right base")
    with open(yaml_path, encoding="utf-8") as f:
        p = yaml.safe_load(f)
    check(p["cell"]["separation"] == 0.9 and p["cell"]["mount_z"] == 0.25, "yaml cell")
    lim = [joints[f"left_joint_{i}"].find("limit") for i in range(1, 7)]
    for key, attr in (("lower", "lower"), ("upper", "upper"), ("velocity", "velocity")):
        check([float(x.get(attr)) for x in lim] == p["arm"]["joints"][key], f"yaml {key} = urdf")
    check(close(p["arm"]["joints"]["velocity"],
                [0.5 * v for v in p["arm"]["joints"]["velocity_catalogue"]], 1e-12),
          "velocity = velocity_fraction x catalogue speed")
    check([c["radius"] for c in p["safety"]["capsules"]] == [0.1, 0.09, 0.07, 0.06, 0.05, 0.04],
          "yaml capsule radii")
    radius = {c.get("name"): float(c.find("geometry/*").get("radius"))
              for c in robot.iter("collision")}
    check(radius.get("right_upper_arm_cylinder") == 0.07 and
          radius.get("left_tool_sphere_b") == 0.04, "urdf capsule radii")

    # Bad files: the key and the line on stderr, exit 1, nothing written to stdout.
    bad_cases = {"range": "[cell]\nseparation_m = 0.1\n", "typo": "[cell]\nseperation_m = 1\n",
                 "syntax": "[cell\n"}
    for what, text in bad_cases.items():
        with open(cfg, "w", encoding="utf-8") as f:
            f.write(text)
        rc, out, err = run("urdf", "--config", cfg)
        check(rc == 1 and out == "" and "bad configuration" in err, f"urdf bad config {what}: {rc}")
    rc, out, err = run("urdf", "--config", os.path.join(tmp, "missing.toml"))
    check(rc == 1 and out == "" and err != "", "urdf missing config")
    rc, out, err = run("urdf", "-o", os.path.join(tmp, "no", "such", "dir.urdf"))
    check(rc == 1 and "cannot write" in err, "urdf unwritable output")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("c3-kin CLI: all checks passed")
