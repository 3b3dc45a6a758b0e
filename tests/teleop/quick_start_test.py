#!/usr/bin/env python3
"""docs/operator.md's "Quick start without a robot or a Leap", word for word (issue 28 item 3).

The commands of the section's first sh block run as written, from the source tree, with
three substitutions that keep parallel tests apart: $B is this build's bin directory, the
control socket /tmp/c3.sock is one in a temporary directory, and the operator page listens
on a free port (the quick start's config with `[ui] listen = "127.0.0.1:0"` appended). The
build line (run-main.sh) is skipped: ctest has built the programs.

Then what an operator does next, each checked: the session powers, its status answers, the
page answers, an e-stop faults it, a reset clears it, a servo-on powers it again, and the
session is still there after the recording has looped twice, until SIGTERM ends it.

A host that stalls the controller past its slip budget faults it (that is the controller
being right); the test then cannot tell and exits 77 (skipped), like stall_test.sh.

Usage: quick_start_test.py BIN_DIR SOURCE_DIR
"""
import http.client
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time

GUARD_S = 60  # the longest wait for any one condition: a guard against a hang, not a measure
failures = []


def check(name, cond, detail=""):
    print(("ok   " if cond else "FAIL ") + name + ("" if cond else f": {detail}"))
    if not cond:
        failures.append(name)
    return cond


def quick_start_commands(src):
    """The shell lines of the quick start's first sh block (comments and blanks dropped)."""
    with open(os.path.join(src, "docs", "operator.md")) as f:
        text = f.read()
    section = text.split("## Quick start without a robot or a Leap", 1)[1]
    block = section.split("```sh\n", 1)[1].split("```", 1)[0]
    lines = []
    for raw in block.splitlines():
        line = raw.split("  #", 1)[0].strip()
        if line and not line.startswith("#"):
            lines.append(line)
    return lines


class Skip(Exception):
    pass


def main():
    bin_dir, src = sys.argv[1], os.path.abspath(sys.argv[2])
    lines = quick_start_commands(src)
    check("the quick start builds with run-main.sh", any("run-main.sh" in ln for ln in lines),
          str(lines))
    check("... and sets B to the programs", any(ln.startswith("B=") for ln in lines), str(lines))
    live = [ln for ln in lines if "c3-teleop" in ln]
    ctl_lines = [ln for ln in lines if "c3-ctl" in ln]
    if not check("the quick start starts one c3-teleop in the background",
                 len(live) == 1 and live[0].endswith("&"), str(live)):
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        return run(bin_dir, src, tmp, live[0], ctl_lines)


def substituted(line, bin_dir, sock, config):
    words = [w.replace("$B", bin_dir) for w in shlex.split(line.rstrip("&").strip())]
    out = []
    for w in words:
        w = w.replace("/tmp/c3.sock", sock)
        if w.endswith(".toml") and os.path.isfile(os.path.join(config[0], w)):
            with open(os.path.join(config[0], w)) as f:
                text = f.read()
            with open(config[1], "w") as f:
                f.write(text + '\n[ui]\nlisten = "127.0.0.1:0"\n')
            w = config[1]
        out.append(w)
    return out


def run(bin_dir, src, tmp, live_line, ctl_lines):
    sock = os.path.join(tmp, "c3.sock")
    cfg = os.path.join(tmp, "quick-start.toml")
    cmd = substituted(live_line, bin_dir, sock, (src, cfg))
    check("the quick start names its desktop config", cfg in cmd, live_line)
    out_path = os.path.join(tmp, "out")
    out = open(out_path, "w")
    p = subprocess.Popen(cmd, cwd=src, stdout=out, stderr=subprocess.STDOUT,
                         start_new_session=True)
    ctl = os.path.join(bin_dir, "c3-ctl")

    def c3ctl(*args):
        r = subprocess.run([ctl, "--socket", sock, "--timeout-ms", "10000", *args],
                           capture_output=True, text=True)
        try:
            reply = json.loads(r.stdout) if r.stdout.strip() else {}
        except ValueError:
            reply = {}
        return r.returncode, reply

    def wait_for(what, cond):
        deadline = time.monotonic() + GUARD_S
        while time.monotonic() < deadline:
            if p.poll() is not None:
                return None
            rc, s = c3ctl("status")
            if rc == 0 and s.get("state") == "Fault" and s.get("last_fault") == "slip_budget":
                raise Skip(f"{what}: the host stalled the controller past its slip budget")
            if rc == 0 and cond(s):
                return s
            time.sleep(0.1)
        return None

    try:
        deadline = time.monotonic() + GUARD_S
        while not os.path.exists(sock) and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        # The quick start's own c3-ctl lines, in order.
        for line in ctl_lines:
            words = substituted(line, bin_dir, sock, (src, cfg))
            r = subprocess.run(words, cwd=src, capture_output=True, text=True)
            check(f"`{line}` exits 0", r.returncode == 0, f"rc {r.returncode}: {r.stdout}{r.stderr}")
        s = wait_for("power", lambda s: s.get("state") in ("Standby", "Teleop"))
        check("the session is powered (Standby or Teleop)", s is not None)
        with open(out_path) as f:
            m = re.search(r"operator page http://127\.0\.0\.1:(\d+)/", f.read())
        if check("it prints the operator page's address", m is not None):
            port = int(m.group(1))
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=GUARD_S)
            c.request("GET", "/", headers={"Host": f"127.0.0.1:{port}"})
            r = c.getresponse()
            check("the operator page answers (200)", r.status == 200, str(r.status))
            c.close()
        rc, reply = c3ctl("estop")
        check("estop exits 0", rc == 0, str(reply))
        s = wait_for("e-stop", lambda s: s.get("state") == "Fault")
        check("... and the controller is in Fault", s is not None)
        rc, reply = c3ctl("reset")
        check("reset exits 0", rc == 0, str(reply))
        s = wait_for("reset", lambda s: s.get("state") == "ServoOff")
        check("... and the controller is in ServoOff", s is not None)
        rc, reply = c3ctl("servo-on")
        check("servo-on again exits 0", rc == 0, str(reply))
        s = wait_for("loops", lambda s: s.get("state") in ("Standby", "Teleop") and
                     s.get("input", {}).get("loops", 0) >= 2)
        check("the session lasts: powered after the recording looped twice", s is not None,
              "process ended" if p.poll() is not None else "")
        check("... and c3-teleop still runs", p.poll() is None)
    except Skip as e:
        print(f"SKIP: {e}")
        return 77
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
        try:
            rc = p.wait(timeout=GUARD_S)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            rc = p.wait()
        out.close()
    check("SIGTERM ends it with a controlled stop (exit 0)", rc == 0, f"rc {rc}")
    if failures:
        with open(out_path) as f:
            print(f.read()[-3000:])
        print(f"{len(failures)} failed")
        return 1
    print("quick start: all passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
