#!/usr/bin/env python3
"""The tools' command lines without hardware or a CAN interface: c3-canopen-check,
c3-fake-drive, c3-jitter and c3-leap-bridge. Exit codes and messages of the refusals
(bad options, an interface that does not exist), the bus-load report, and what c3-jitter
measures and writes (cycle count, controller state, histogram layout). Never a wall time.

Usage: programs_cli_test.py <bin dir> <source dir>
"""
import json
import os
import stat
import subprocess
import sys
import tempfile

BIN = sys.argv[1]
SRC = sys.argv[2]
NO_IFACE = "c3nosuch0"  # an interface name no host has
failures = []


def run(exe, *args):
    p = subprocess.run([os.path.join(BIN, exe), *map(str, args)], capture_output=True,
                       text=True, check=False, timeout=240)
    return p.returncode, p.stdout, p.stderr


def check(cond, what, out=""):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
        if out:
            print(out)


# --- c3-canopen-check ----------------------------------------------------------------------
rc, out, err = run("c3-canopen-check", "--iface", "vcan0,vcan1", "--bus-load")
check(rc == 0, f"canopen-check --bus-load: exit {rc}", err)
check(out.strip() != "" and "check:" not in out and "RESULT" not in out,
      "canopen-check --bus-load prints the load only", out)
rc, out, err = run("c3-canopen-check", "--iface", "vcan0")
check(rc == 2, f"canopen-check, one interface for two buses: exit {rc}")
check("12 joints at 6 per bus need 2 interfaces" in err, "canopen-check: interfaces message", err)
rc, out, err = run("c3-canopen-check", "--iface", "vcan0", "--nodes-per-bus", "12", "--bus-load")
check(rc in (0, 1), f"canopen-check, 12 nodes on one bus --bus-load: exit {rc}", err)
rc, out, err = run("c3-canopen-check", "--iface", f"{NO_IFACE},{NO_IFACE}1")
lines = out.strip().splitlines()
check(rc == 1, f"canopen-check on a missing interface: exit {rc}", out + err)
check("check: bus load: ok" in lines, "canopen-check: bus load checked before the boot", out)
check(any(ln.startswith("check: boot: FAIL") for ln in lines), "canopen-check: boot FAIL line",
      out)
check(lines and lines[-1].startswith("RESULT FAIL: boot: "), "canopen-check: RESULT FAIL boot",
      out)
rc, out, err = run("c3-canopen-check", "--iface", f"{NO_IFACE},{NO_IFACE}1",
                   "--socketcan-selftest")
lines = out.strip().splitlines()
check(rc == 1, f"canopen-check --socketcan-selftest on a missing interface: exit {rc}")
check(any(ln.startswith("check: socketcan self-test: FAIL") for ln in lines),
      "canopen-check: self-test FAIL line", out)
check(lines and lines[-1].startswith("RESULT FAIL: socketcan self-test: "),
      "canopen-check: RESULT FAIL self-test", out)
check(not any(ln.startswith("check: boot") for ln in lines),
      "canopen-check: no boot after a failed self-test", out)

# --- c3-fake-drive -------------------------------------------------------------------------
rc, out, err = run("c3-fake-drive", "--nodes", "0-3")
check(rc == 2 and "outside 1..127" in err, f"fake-drive --nodes 0-3: exit {rc}", err)
rc, out, err = run("c3-fake-drive", "--nodes", "1-x")
check(rc == 2 and "cannot read node list item" in err, f"fake-drive --nodes 1-x: exit {rc}", err)
rc, out, err = run("c3-fake-drive", "--nodes", "1-2", "--start-deg", "10")
check(rc == 2 and "one angle per node (2)" in err, f"fake-drive --start-deg count: exit {rc}",
      err)
rc, out, err = run("c3-fake-drive", "--iface", NO_IFACE, "--nodes", "3")
check(rc == 1 and "c3-fake-drive: node 3: " in err, f"fake-drive on a missing interface: exit {rc}",
      err)
check("node(s) on" not in out, "fake-drive: no start line when a socket failed", out)

# --- c3-jitter -----------------------------------------------------------------------------
with tempfile.TemporaryDirectory() as tmp:
    rc, out, err = run("c3-jitter", "-D", "5x")
    check(rc == 1 and "bad --duration '5x'" in err, f"jitter -D 5x: exit {rc}", err)

    js = os.path.join(tmp, "full.json")
    # A 1 ms period: slips (exit 3) are the machine's figures, not the program's, and
    # are no failure here.
    rc, out, err = run("c3-jitter", "-i", "1000", "-l", "300", "--work", "full", "-q", "--json", js)
    check(rc in (0, 3), f"jitter --work full: exit {rc}", out + err)
    check("c3-jitter: period" not in err, "jitter -q: no start line", err)
    j = json.load(open(js)) if os.path.exists(js) else {}
    check(j.get("cycles") == 300, f"jitter: 300 cycles, got {j.get('cycles')}")
    # Teleop, unless slips spent the controller's slip budget (a Fault, as in c3-teleop).
    state = j.get("controller_state")
    check(state == "Teleop" or (state == "Fault" and j.get("slips", 0) > 0),
          f"jitter: state {state} after {j.get('slips')} slips")
    check(j.get("work") == "full" and j.get("interval_us") == 1000, "jitter: json options", str(j))
    check((j.get("slips", 0) > 0) == (rc == 3), "jitter: exit 3 exactly when cycles slipped",
          str(j))
    for k in ("wakeup_ns", "exec_ns"):
        p = j.get(k, {})
        check(set(p) == {"min", "avg", "p50", "p99", "p99.9", "p99.99", "max"},
              f"jitter: {k} keys", str(p))
        check(p.get("min", 1) <= p.get("p50", 0) <= p.get("max", -1), f"jitter: {k} order", str(p))
    check(out.startswith("c3-jitter: 300 cycles at 1000 us"), "jitter summary line", out)
    check(f", controller state {state}" in out, "jitter: state in the slips line", out)

    hist = os.path.join(tmp, "wake.hist")
    ehist = os.path.join(tmp, "exec.hist")
    rc, out, err = run("c3-jitter", "-i", "1000", "-l", "50", "--work", "empty", "-h", "20",
                       "--histfile", hist, "--exec-histfile", ehist)
    check(rc in (0, 3), f"jitter --work empty -h: exit {rc}", out + err)
    check("c3-jitter: period 1000 us" in err and "50 loops" in err, "jitter start line", err)
    check("controller state" not in out, "jitter --work empty: no controller state", out)
    for h in (hist, ehist):
        text = open(h).read() if os.path.exists(h) else ""
        rows = [ln for ln in text.splitlines() if not ln.startswith("#")]
        check(text.startswith("# Histogram\n") and len(rows) == 20, f"{h}: 20 buckets", text)
        check("# Total: 000000050" in text, f"{h}: total", text)
        check(sum(int(r.split()[1]) for r in rows) <= 50, f"{h}: counts", text)

    rc, out, err = run("c3-jitter", "-i", "1000", "-l", "20", "--work", "empty", "--png",
                       os.path.join(tmp, "x.png"))
    check(rc == 1 and "--png needs -h US and --histfile PATH" in err, f"jitter --png: exit {rc}",
          err)
    rc, out, err = run("c3-jitter", "-i", "1000", "-l", "20", "--work", "empty", "-h", "10",
                       "--histfile", os.path.join(tmp, "no", "such", "dir"))
    check(rc == 1 and "cannot write" in err, f"jitter unwritable --histfile: exit {rc}", err)

# --- c3-leap-bridge ------------------------------------------------------------------------
with tempfile.TemporaryDirectory() as tmp:
    rc, out, err = run("c3-leap-bridge", "--input", "replay:x.jsonl")
    check(rc == 1 and "--input and --output are required" in err, f"bridge no output: exit {rc}",
          err)
    rec = os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")
    rc, out, err = run("c3-leap-bridge", "--input", f"replay:{rec}", "--output", "tcp:1")
    check(rc == 1 and "expected shm:NAME or udp:HOST:PORT" in err, f"bridge bad output: exit {rc}",
          err)
    rc, out, err = run("c3-leap-bridge", "--input", f"replay:{rec}", "--output", "udp:127.0.0.1:9")
    check(rc == 1 and "udp output needs --key-file" in err, f"bridge udp no key: exit {rc}", err)
    key = os.path.join(tmp, "k.key")
    rc, out, err = run("c3-leap-bridge", "--gen-key", key)
    check(rc == 0 and "wrote a new key" in out, f"bridge --gen-key: exit {rc}", err)
    check(os.path.exists(key) and stat.S_IMODE(os.stat(key).st_mode) == 0o600,
          "bridge --gen-key: mode 0600")
    rc, out, err = run("c3-leap-bridge", "--input", "bogus:1", "--output", "shm:x")
    check(rc == 1, f"bridge bad input spec: exit {rc}", err)

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("all passed")
