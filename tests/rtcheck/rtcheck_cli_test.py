#!/usr/bin/env python3
"""c3-rtcheck on this host: the report names every check with a verdict, --json parses and
has every id with found/verdict/fix, --config and --cpu set the RT CPU, bad arguments exit 1.
Never asserts a verdict of this host (CI hosts differ) nor a wall time.

Usage: rtcheck_cli_test.py <path to c3-rtcheck>
"""
import json
import os
import subprocess
import sys
import tempfile

EXE = sys.argv[1]
IDS = ["preempt_rt", "sched_fifo", "rlimit_rtprio", "mlockall", "rlimit_memlock", "rt_cpu",
       "isolation", "smt", "can_irq_affinity", "irq_default_affinity", "rt_throttling",
       "cstates", "cpu_dma_latency", "cpufreq", "thp", "swap", "clocksource"]
VERDICTS = {"ok", "warn", "bad", "unknown"}
failures = []


def run(*args):
    p = subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, check=False,
                       timeout=60)
    return p.returncode, p.stdout, p.stderr


def check(cond, what, out=""):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
        if out:
            print(out)


rc, out, err = run()
check(rc in (0, 2, 3), f"text report: exit {rc}", err)
lines = out.splitlines()
for cid in IDS:
    hit = [ln for ln in lines if ln.startswith("[") and f"] {cid} " in ln + " "]
    check(len(hit) == 1, f"text report names {cid} once", out)
    if hit:
        check(hit[0][1:hit[0].index("]")].strip() in VERDICTS, f"{cid}: a verdict", hit[0])
check(any(ln.startswith("summary: ") and f"exit {rc}" in ln for ln in lines),
      "text report: summary with the exit code", out)

rc_json, out, err = run("--json")
check(rc_json == rc, f"--json exits as the report does ({rc_json} vs {rc})", err)
try:
    doc = json.loads(out)
except json.JSONDecodeError as e:
    doc = {}
    check(False, f"--json parses: {e}", out)
checks = doc.get("checks", [])
check([c.get("id") for c in checks] == IDS, "--json: every id, in order", out)
for c in checks:
    check(set(c) >= {"id", "found", "verdict", "fix"}, f"--json {c.get('id')}: fields", str(c))
    check(c.get("verdict") in VERDICTS, f"--json {c.get('id')}: verdict", str(c))
    check(isinstance(c.get("found"), str) and c["found"] != "", f"--json {c.get('id')}: found")
    if c.get("verdict") in ("warn", "bad"):
        check(c.get("fix", "") != "", f"--json {c.get('id')}: a fix for {c['verdict']}")
check(doc.get("exit_code") == rc_json, "--json: exit_code field")
check(doc.get("target", {}).get("rt_cpu") == 1, "--json: default rt.cpu 1 (kRtTask.cpu)")

with tempfile.TemporaryDirectory() as d:
    cfg = os.path.join(d, "teleop.toml")
    with open(cfg, "w", encoding="utf-8") as f:
        f.write("[rt]\ncpu = 0\npriority = 80\nperiod_ms = 1.0\ncpu_dma_latency_us = -1\n"
                "[canopen]\ninterfaces = [\"can0\", \"can1\"]\n")
    rc2, out, err = run("--json", "--config", cfg)
    t = json.loads(out).get("target", {}) if rc2 in (0, 2, 3) else {}
    check(t == {"rt_cpu": 0, "rt_priority": 80, "period_ns": 1000000, "cpu_dma_latency_us": -1},
          "--config: rt.* keys read", out + err)
    rc2, out, err = run("--json", "--config", cfg, "--cpu", "-1")
    check(rc2 in (0, 2, 3) and json.loads(out)["target"]["rt_cpu"] == -1,
          "--cpu overrides the config", err)
    with open(cfg, "w", encoding="utf-8") as f:
        f.write("[rt]\ncpu = \"one\"\n")
    rc2, out, err = run("--config", cfg)
    check(rc2 == 1 and "rt.cpu" in err, f"bad rt.cpu: exit {rc2}", err)
    with open(cfg, "w", encoding="utf-8") as f:
        f.write("[rt\n")
    rc2, out, err = run("--config", cfg)
    check(rc2 == 1, f"unparsable config: exit {rc2}", err)
rc2, out, err = run("--config", "/nonexistent/c3.toml")
check(rc2 == 1 and "cannot read" in err, f"missing config: exit {rc2}", err)
rc2, out, err = run("--cpu", "x")
check(rc2 == 1, f"--cpu x: exit {rc2}", err)
rc2, out, err = run("--bogus")
check(rc2 == 1 and "usage" in err, f"unknown option: exit {rc2}", err)

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("c3-rtcheck CLI: ok")
