#!/usr/bin/env python3
"""Session folders from someone else (issue 30 items 1, 2, 4, 8; ADR 0108).

Records one short live session on the simulated bus, then hands c3-teleop folders built
from it with what a hostile author could put there, and checks what it does:
- --analyse never writes through a symlink planted in the folder (report.*, ticks_*.csv,
  frames_*.csv, dangling or not): the outside files are unchanged;
- --analyse refuses a malformed session with exit 3 and a message naming the file and the
  field or line: wrong-typed session.json fields, ../ paths, a FIFO, /dev/zero, times that
  go backwards or start at -1e300 or jump, a missing or symlinked config.toml; it never
  aborts, hangs or eats the memory (each run has a generous timeout, only as a guard);
- a non-finite q_act is a violation (exit 5), not a clean report;
- --record refuses an existing non-empty folder (exit 3) and never writes through a
  telemetry.csv symlink planted in it.

Usage: hostile_session_test.py BIN_DIR SOURCE_DIR
No wall time is asserted: the timeouts only stop a run that hangs.
"""

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

GUARD_S = 60  # a run that takes longer hangs (a clean analysis takes seconds)

failures = []


def check(name, cond, detail=""):
    print(("ok   " if cond else "FAIL ") + name + ("" if cond else f": {detail}"))
    if not cond:
        failures.append(name)


def run(args, cwd=None, preexec=None):
    """(exit code, stdout + stderr); exit code None when the guard timeout hit."""
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         cwd=cwd, start_new_session=True, preexec_fn=preexec)
    try:
        out, _ = p.communicate(timeout=GUARD_S)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
        return None, out
    return p.returncode, out


def load_json(path):
    """The object in a JSON file, {} when there is none (the check that reads it fails)."""
    try:
        with open(path) as f:
            j = json.load(f)
        return j if isinstance(j, dict) else {}
    except (OSError, ValueError):
        return {}


def copy_session(src, dst, deep=False):
    """dst: a copy of the session folder src. Hard links unless deep (every file stays a
    regular file; a variant replaces a file by writing a new one, never in place); deep
    where the program under test may write over the files (a build that overwrites)."""
    os.mkdir(dst)
    for n in os.listdir(src):
        if n.startswith("report") or n.endswith(".png") or n.startswith(("ticks_", "frames_")):
            continue
        (shutil.copyfile if deep else os.link)(os.path.join(src, n), os.path.join(dst, n))


def replace(path, text):
    os.unlink(path)
    with open(path, "w") as f:
        f.write(text)


def edit_json(d, change):
    p = os.path.join(d, "session.json")
    with open(p) as f:
        s = json.load(f)
    change(s)
    replace(p, json.dumps(s, indent=2))


def edit_telemetry(d, change):
    """change(rows, header) edits the list of split data rows of telemetry.csv in place."""
    p = os.path.join(d, "telemetry.csv")
    with open(p) as f:
        lines = f.read().splitlines()
    header = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:] if ln]
    change(rows, header)
    replace(p, "\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n")


def main():
    bin_dir, src = sys.argv[1], sys.argv[2]
    teleop = os.path.join(bin_dir, "c3-teleop")
    tmp = tempfile.mkdtemp(prefix="c3-hostile-")
    try:
        return body(teleop, src, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def body(teleop, src, tmp):
    cfg = os.path.join(tmp, "c.toml")
    with open(cfg, "w") as f:
        f.write("[rt]\nslip_max_consecutive = 1000\nslip_max_per_second = 100000\n"
                "[report]\nsweep = false\n[ui]\nenabled = false\n")
    rec = os.path.join(src, "data", "three-claps.v6.jsonl.gz")
    # The session folder --record leaves, made deterministically: the recording through the
    # controller in simulated time (--report, its telemetry kept), session.json as --record
    # writes it at the end, the recording as the frames file, the configuration.
    base = os.path.join(tmp, "base")
    os.mkdir(base)
    rc, out = run([teleop, "--config", cfg, "--bus", "sim", "--input", "replay:" + rec,
                   "--report", os.path.join(tmp, "sim"), "--no-plots",
                   "--telemetry", os.path.join(base, "telemetry.csv")])
    if rc != 0:
        print(out)
        print("FAIL the base session could not be made")
        return 1
    shutil.copyfile(rec, os.path.join(base, "frames.v6.jsonl.gz"))
    shutil.copyfile(cfg, os.path.join(base, "config.toml"))
    zero = {k: 0 for k in ("segments", "stretched", "catch_ups", "unsynchronised")}
    session = {"input": {"spec": "replay:" + rec}, "bus": "sim", "config_file": cfg,
               "started_unix_s": 1700000000, "frames_file": "frames.v6.jsonl.gz",
               "config": "config.toml", "telemetry": "telemetry.csv", "finished": True,
               "final_state": "ServoOff",
               "status": {"state": "ServoOff", "counters": {"stop_requests": 0}},
               "plan_limits": {"left": dict(zero), "right": dict(zero)}}
    with open(os.path.join(base, "session.json"), "w") as f:
        json.dump(session, f, indent=2)
    # A live run only for --record's refusals: they happen before anything runs.
    live = [teleop, "--config", cfg, "--bus", "sim", "--input", "replay:" + rec,
            "--duration", "1", "--control-socket", os.path.join(tmp, "s.sock")]

    outside = os.path.join(tmp, "outside.txt")

    def plant_outside():
        with open(outside, "w") as f:
            f.write("outside, untouched\n")

    def outside_untouched():
        with open(outside) as f:
            return f.read() == "outside, untouched\n"

    # --- item 8: --record refuses an existing session folder ---------------------------
    again = os.path.join(tmp, "again")  # a copy: the base must survive a build that overwrites
    copy_session(base, again, deep=True)
    with open(os.path.join(again, "session.json")) as f:
        before = f.read()
    rc, out = run(live + ["--record", again])
    with open(os.path.join(again, "session.json")) as f:
        after = f.read()
    check("record: an existing session folder is refused (exit 3)", rc == 3, f"rc {rc}: {out}")
    check("record: ... saying it is not empty", "not empty" in out, out)
    check("record: ... and its session.json is unchanged", before == after)

    # --- item 2: --record never writes through a planted telemetry.csv symlink ---------
    plant_outside()
    planted = os.path.join(tmp, "planted")
    os.mkdir(planted)
    os.symlink(outside, os.path.join(planted, "telemetry.csv"))
    rc, out = run(live + ["--record", planted])
    check("record: a folder with a planted telemetry.csv symlink is refused", rc == 3,
          f"rc {rc}: {out}")
    check("record: ... and the file it points to is unchanged", outside_untouched())

    # --- item 8: a write that fails under --record is said at once, once ---------------
    # A file size limit stands in for a full disk (EFBIG where ENOSPC would be).
    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    full = os.path.join(tmp, "full")
    rc, out = run(live + ["--record", full], preexec=small_files)
    said = [ln for ln in out.splitlines() if "cannot write" in ln and "telemetry.csv" in ln]
    check("record: a failed telemetry write is said once, with the path and the errno text",
          len(said) == 1 and "File too large" in said[0], out[-1500:])
    stop = out.find("controlled stop")
    check("record: ... while the session runs (before its stop)",
          said != [] and stop >= 0 and out.find(said[0]) < stop, out[-1500:])
    complete = load_json(os.path.join(full, "session.json")).get("finished") is True
    check("record: ... and session.json is complete", complete)
    # ... and `c3-ctl status` shows it while the session runs (until SIGTERM stops it).
    full2 = os.path.join(tmp, "full2")
    sock = os.path.join(tmp, "s2.sock")
    ctl = os.path.join(os.path.dirname(teleop), "c3-ctl")
    looping = os.path.join(tmp, "looping.toml")  # runs until stopped: the replay loops
    with open(cfg) as f, open(looping, "w") as g:
        g.write(f.read() + "[input.replay]\nloop = true\n")
    args = [looping if a == cfg else a for a in live[:-4]]
    p = subprocess.Popen(args + ["--control-socket", sock, "--record", full2],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, preexec_fn=small_files)
    shown = None
    try:
        deadline = time.monotonic() + GUARD_S  # a guard against a hang, not a measure
        while time.monotonic() < deadline and p.poll() is None:
            r = subprocess.run([ctl, "--socket", sock, "status"], capture_output=True, text=True)
            rec_st = json.loads(r.stdout).get("record", {}) if r.returncode == 0 else {}
            if rec_st.get("telemetry_write_error"):
                shown = rec_st
                break
            time.sleep(0.1)
    finally:
        os.killpg(p.pid, signal.SIGTERM)
        p.wait()
    check("record: ... and `c3-ctl status` shows the failed write while it runs",
          shown is not None and "File too large" in shown["telemetry_write_error"] and
          shown["complete_so_far"] is False and shown["dir"] == full2, str(shown))

    # --- item 1: --analyse never writes through symlinks in the folder -----------------
    plant_outside()
    links = os.path.join(tmp, "links")
    copy_session(base, links)
    os.rename(os.path.join(links, "config.toml"), os.path.join(tmp, "links-config.toml"))
    names = ["report.md", "report.json", "ticks_left.csv", "ticks_right.csv",
             "frames_left.csv", "frames_right.csv", "fig5_1_latency_left.png"]
    for n in names:
        os.symlink(outside, os.path.join(links, n))
    dangling = os.path.join(tmp, "created-through-a-dangling-link")
    os.symlink(dangling, os.path.join(links, "report.html"))
    rc, out = run([teleop, "--analyse", links, "--config",
                   os.path.join(tmp, "links-config.toml")])
    check("analyse: the session with planted symlinks is analysed (exit 0)", rc == 0,
          f"rc {rc}: {out}")
    check("analyse: the file the symlinks point to is unchanged", outside_untouched())
    check("analyse: nothing is created through a dangling symlink", not os.path.lexists(dangling))
    for n in ["report.md", "report.json", "report.html"]:
        p = os.path.join(links, n)
        check(f"analyse: {n} is a new regular file", os.path.isfile(p) and not os.path.islink(p))
    rj = load_json(os.path.join(links, "report.json"))
    check("analyse: the report names the configuration it used",
          rj.get("session", {}).get("config", "").endswith("links-config.toml"),
          str(rj.get("session")))

    # --- item 4: malformed sessions are exit 3, named, never an abort or a hang --------
    n_case = [0]

    def refused(name, make, want, extra=()):
        n_case[0] += 1
        d = os.path.join(tmp, f"case{n_case[0]}")
        copy_session(base, d)
        make(d)
        rc, out = run([teleop, "--analyse", d, "--no-plots", *extra])
        ok = rc == 3 and all(w in out for w in want)
        check(f"analyse refuses {name} (exit 3, names {want})", ok,
              f"rc {rc} (None: hung past {GUARD_S} s; negative: a signal): {out[-600:]}")
        return d

    def field(key, value):
        def set_it(s):
            s[key] = value
        return set_it

    refused('"telemetry": 5', lambda d: edit_json(d, field("telemetry", 5)),
            ["session.json", "field telemetry"])
    refused('"finished": "yes"', lambda d: edit_json(d, field("finished", "yes")),
            ["session.json", "field finished"])
    refused('"status": 5', lambda d: edit_json(d, field("status", 5)),
            ["session.json", "field status"])
    refused('plan_limits {"left": 3}', lambda d: edit_json(d, field("plan_limits", {"left": 3})),
            ["session.json", "field plan_limits.left"])
    refused("a counter of the wrong type",
            lambda d: edit_json(d, lambda s: s["status"]["counters"].update(stop_requests=-1)),
            ["session.json", "field status.counters.stop_requests"])
    refused("a session.json that is not JSON",
            lambda d: replace(os.path.join(d, "session.json"), '{\n  "bus": "sim",\n  oops\n}\n'),
            ["session.json", "line 3"])
    refused('"telemetry": "../../../etc/passwd"',
            lambda d: edit_json(d, field("telemetry", "../../../etc/passwd")),
            ["field telemetry", "not a plain file name"])
    refused('"frames_file": "/etc/passwd"',
            lambda d: edit_json(d, field("frames_file", "/etc/passwd")),
            ["field frames_file", "not a plain file name"])

    def fifo(d):
        os.unlink(os.path.join(d, "telemetry.csv"))
        os.mkfifo(os.path.join(d, "telemetry.csv"))
    refused("a FIFO as telemetry.csv", fifo, ["telemetry.csv", "FIFO"])

    def dev_zero(name):
        def make(d):
            os.unlink(os.path.join(d, name))
            os.symlink("/dev/zero", os.path.join(d, name))
        return make
    refused("/dev/zero (a symlink) as telemetry.csv", dev_zero("telemetry.csv"),
            ["telemetry.csv", "symlink"])
    refused("/dev/zero as telemetry-ik.csv", dev_zero("telemetry-ik.csv"),
            ["telemetry-ik.csv", "symlink"])
    refused("/dev/zero as the frames file", dev_zero("frames.v6.jsonl.gz"),
            ["frames.v6.jsonl.gz", "symlink"])
    refused("/dev/zero as session.json", dev_zero("session.json"), ["session.json", "symlink"])

    def t_col(header):
        return header.index("t_s")

    def backwards(rows, header):
        rows[5][t_col(header)] = "0.0000001"
    refused("a t_s that goes backwards", lambda d: edit_telemetry(d, backwards),
            ["telemetry.csv:7", "t_s", "back"])

    def huge_negative(rows, header):
        rows[0][t_col(header)] = "-1e300"
    refused("a t_s that starts at -1e300", lambda d: edit_telemetry(d, huge_negative),
            ["telemetry.csv:2", "t_s", "not a time"])

    def jump(rows, header):
        rows[-1][t_col(header)] = "9000000"
    refused("a t_s that jumps by 100 days", lambda d: edit_telemetry(d, jump),
            ["telemetry.csv", "periods"])

    def no_config(d):
        os.unlink(os.path.join(d, "config.toml"))
    refused("a session without its config.toml", no_config, ["config.toml", "--config"])

    def config_link(d):
        os.unlink(os.path.join(d, "config.toml"))
        os.symlink(cfg, os.path.join(d, "config.toml"))
    refused("a config.toml that is a symlink", config_link, ["config.toml", "symlink"])

    def config_fifo(d):
        os.unlink(os.path.join(d, "config.toml"))
        os.mkfifo(os.path.join(d, "config.toml"))
    refused("a config.toml that is a FIFO", config_fifo, ["config.toml", "FIFO"])

    # --- item 4: a non-finite measured value is a violation ----------------------------
    d = os.path.join(tmp, "inf")
    copy_session(base, d)

    def inf_q_act(rows, header):
        c = header.index("left_q_act1")
        for r in rows[len(rows) // 2:len(rows) // 2 + 10]:
            r[c] = "inf"
    edit_telemetry(d, inf_q_act)
    rc, out = run([teleop, "--analyse", d, "--no-plots"])
    check("analyse: q_act = inf is a violation (exit 5)", rc == 5, f"rc {rc}: {out[-600:]}")
    v = load_json(os.path.join(d, "report.json")).get("violations", {})
    check("analyse: ... counted as measured_not_finite",
          v.get("measured_not_finite", 0) >= 10, str(v))

    print(f"{len(failures)} failed" if failures else "all passed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
