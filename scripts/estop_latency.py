#!/usr/bin/env python3
"""E-stop latency: from `c3-ctl estop` to the first CiA 402 quick-stop frame on the bus.

  scripts/estop_latency.py [--bin build/release/bin] [--trials 20] [--slow 20 --silent 20]
                           [--period-us 1000 --sync-period-ticks 3] [--keep DIR]

Runs `c3-teleop --bus canopen --canopen-transport virtual` (12 in-process fake CiA 402
drives) with its candump log and RT telemetry, hands from `c3-leap-replay --loop`, and
hostile local clients on the control socket for the whole run (tests/teleop/
hostile_clients.py: slow ones sending a byte every 0.9 s, silent ones; 40 by default).
Each trial: servo-on, wait for Teleop (Standby if no hand engages in 10 s), then
T0 = CLOCK_MONOTONIC just before `c3-ctl estop` is started (--client socket: before the
script connects to the socket itself, without c3-ctl's process start), then reset.

The answer per trial is the time from T0 to the first RPDO1 (0x200 + node) whose
controlword is 0x0002 (CiA 402 quick stop) when there is one after the e-stop, otherwise
to the first controlword change away from 0x000F (enable operation); the report says
which ("quick_stop" or "first_change 0x....").

Clocks. The virtual bus stamps frames in its simulated world time, which the stack
advances to the RT task's clock minus a fixed offset taken at the first cyclic tick
(hal/src/canopen/stack.cpp), so a frame of tick k has world time W_boot + (m_k - m_1):
W_boot is the first cyclic frame (tick 1's SYNC + RPDOs), m_k the tick's CLOCK_MONOTONIC
release time. The e-stop reply carries its tick and m_e (`tick`, `t_ns`); the telemetry
CSV gives m_k - m_1 for every tick. So the frame's monotonic time is
m_1 + (W - W_boot) with m_1 = m_e - (csv_t(k_e) - csv_t(1)), compared with T0.
The script also reports the two parts: T0 -> the RT tick that took the e-stop (host
side: process start of c3-ctl, socket, server loop, next RT tick) and that tick -> the
frame (bus side: the next SYNC exchange). Exit 0 when every trial found its frame.
"""
import argparse
import json
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(SRC, "tests", "teleop"))
import hostile_clients  # noqa: E402

LINE = re.compile(r"^\((\d+)\.(\d+)\)\s+(\S+)\s+([0-9A-Fa-f]+)#([0-9A-Fa-f]*)")


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def ctl(bin_dir, sock, *args, timeout_ms=2000):
    r = subprocess.run([os.path.join(bin_dir, "c3-ctl"), "--socket", sock, "--timeout-ms",
                        str(timeout_ms)] + list(args), capture_output=True, text=True)
    try:
        j = json.loads(r.stdout) if r.stdout.strip() else None
    except json.JSONDecodeError:
        j = None
    return r.returncode, j, r.stderr


def state(bin_dir, sock):
    rc, j, _ = ctl(bin_dir, sock, "status")
    return j.get("state") if j else None


def wait_state(bin_dir, sock, want, timeout_s):
    end = time.monotonic() + timeout_s
    s = None
    while time.monotonic() < end:
        s = state(bin_dir, sock)
        if s in want:
            return s
        time.sleep(0.02)
    return s


def read_candump(path):
    """[(world_ns, can_id, data_bytes)] in file order."""
    frames = []
    with open(path) as f:
        for line in f:
            m = LINE.match(line)
            if not m:
                continue
            sec, frac, _iface, cid, data = m.groups()
            t = int(sec) * 1_000_000_000 + int(frac.ljust(9, "0")[:9])
            frames.append((t, int(cid, 16), bytes.fromhex(data)))
    return frames


def read_csv_ticks(path):
    """{tick: t_s} from the RT telemetry CSV (t_s relative to the logger's t0)."""
    out = {}
    with open(path) as f:
        next(f)
        for line in f:
            a = line.split(",", 2)
            try:
                out[int(a[1])] = float(a[0])
            except (ValueError, IndexError):
                pass
    return out


def is_rpdo1(cid):
    return 0x201 <= cid <= 0x27F


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=os.path.join(SRC, "build", "release", "bin"))
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--slow", type=int, default=20)
    ap.add_argument("--silent", type=int, default=20)
    ap.add_argument("--period-us", type=int, default=1000)
    ap.add_argument("--sync-period-ticks", type=int, default=3)
    ap.add_argument("--client", choices=("c3-ctl", "socket"), default="c3-ctl",
                    help="send the e-stop with c3-ctl (default) or straight over the socket")
    ap.add_argument("--keep", help="keep the logs in this directory")
    a = ap.parse_args()

    tmp = a.keep or tempfile.mkdtemp(prefix="c3-estop-")
    os.makedirs(tmp, exist_ok=True)
    sock = os.path.join(tmp, "c3.sock")
    can_log = os.path.join(tmp, "can.log")
    tel = os.path.join(tmp, "tel.csv")
    cfg = os.path.join(tmp, "estop.toml")
    # The slip budget is widened (as in tests/teleop/cli_test.sh): on a shared machine the
    # loop slips, and this measures the e-stop path, not the machine.
    with open(cfg, "w") as f:
        f.write("[rt]\nperiod_ms = %g\nslip_max_consecutive = 1000\nslip_max_per_second = 100000\n"
                "feedback_timeout_ms = 200.0\n[bus]\nexchange_period_ticks = %d\n[canopen]\n"
                "heartbeat_timeout_ms = 500\ntpdo_miss_limit = 10\nlog = \"%s\"\n"
                % (a.period_us / 1000.0, a.sync_period_ticks, can_log))
    port = free_port()
    replay = subprocess.Popen([os.path.join(a.bin, "c3-leap-replay"), "--loop", "--port",
                               str(port), os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.5)
    teleop_out = open(os.path.join(tmp, "teleop.out"), "w")
    teleop = subprocess.Popen([os.path.join(a.bin, "c3-teleop"), "--config", cfg, "--bus",
                               "canopen", "--canopen-transport", "virtual", "--input",
                               "leap:ws://127.0.0.1:%d/v6.json" % port, "--control-socket", sock,
                               "--telemetry", tel], stdout=teleop_out, stderr=subprocess.STDOUT)
    results = []
    hostile_log = open(os.path.join(tmp, "hostile.out"), "w")
    stop_hostile = threading.Event()
    try:
        for _ in range(200):
            if os.path.exists(sock) and state(a.bin, sock):
                break
            time.sleep(0.05)
        else:
            print("c3-teleop did not come up; see", tmp, file=sys.stderr)
            return 3
        seconds = 3600.0
        ht = threading.Thread(target=hostile_clients.run,
                              args=(sock, a.slow, a.silent, seconds, hostile_log), daemon=True)
        ht.start()
        time.sleep(1.0)
        for i in range(a.trials):
            if state(a.bin, sock) == "Fault":  # e.g. the slip budget on a loaded host
                ctl(a.bin, sock, "reset")
                wait_state(a.bin, sock, ("ServoOff",), 5.0)
            rc, j, err = ctl(a.bin, sock, "servo-on", timeout_ms=5000)
            st = wait_state(a.bin, sock, ("Teleop",), 10.0)
            if st not in ("Teleop", "Standby"):
                print("trial %d: not powered (state %s), skipped" % (i, st), file=sys.stderr)
                ctl(a.bin, sock, "reset")
                wait_state(a.bin, sock, ("ServoOff",), 5.0)
                continue
            time.sleep(0.2)
            if a.client == "socket":
                # The same request without c3-ctl's process start: what the channel and the
                # RT task add on their own.
                t0 = time.monotonic_ns()
                try:
                    c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                    c.settimeout(2.0)
                    c.connect(sock)
                    c.sendall(b"estop\n")
                    buf = b""
                    while b"\n" not in buf:
                        d = c.recv(4096)
                        if not d:
                            break
                        buf += d
                    c.close()
                    j = json.loads(buf.decode())
                    rc, err = (0 if j.get("ok") else 2), ""
                except (OSError, ValueError) as e:
                    rc, j, err = 3, None, str(e)
            else:
                t0 = time.monotonic_ns()
                rc, j, err = ctl(a.bin, sock, "estop")
            t_reply = time.monotonic_ns()
            if rc != 0 or not j:
                print("trial %d: estop exit %d %s %s" % (i, rc, j, err.strip()), file=sys.stderr)
            results.append({"trial": i, "state": st, "t0": t0, "t_reply": t_reply, "rc": rc,
                            "reply": j})
            wait_state(a.bin, sock, ("Fault",), 5.0)
            time.sleep(0.1)
            ctl(a.bin, sock, "reset")
            wait_state(a.bin, sock, ("ServoOff",), 5.0)
            time.sleep(0.1)
    finally:
        teleop.send_signal(signal.SIGTERM)
        try:
            teleop.wait(timeout=30)
        except subprocess.TimeoutExpired:
            teleop.kill()
        replay.terminate()
        replay.wait()
        teleop_out.close()

    frames = read_candump(can_log)
    ticks = read_csv_ticks(tel)
    rpdos = [(t, cid, d) for (t, cid, d) in frames if is_rpdo1(cid) and len(d) >= 2]
    if not rpdos or 1 not in ticks:
        print("no cyclic frames or no tick 1 in the telemetry; see", tmp, file=sys.stderr)
        return 1
    w_boot = rpdos[0][0]
    period_ns = a.period_us * 1000
    rows = []
    for r in results:
        j = r["reply"]
        if not j or "t_ns" not in j or j.get("tick") not in ticks:
            rows.append(dict(r, found=None))
            continue
        k_e, m_e = j["tick"], j["t_ns"]
        m_1 = m_e - round((ticks[k_e] - ticks[1]) * 1e9)
        w_e = w_boot + (m_e - m_1)
        # Within 1 s after the e-stop tick: the first quick stop (0x0002) if any, else the
        # first controlword change away from 0x000F (enable operation).
        last = {}
        quick = None
        change = None
        for (t, cid, d) in rpdos:
            cw = d[0] | (d[1] << 8)
            if t < w_e:
                last[cid] = cw
                continue
            if t > w_e + 1_000_000_000:
                break
            if quick is None and cw == 0x0002:
                quick = (t, cid, cw, "quick_stop")
            if change is None and cw != 0x000F and last.get(cid) == 0x000F:
                change = (t, cid, cw, "first_change 0x%04X" % cw)
            last[cid] = cw
        found = quick or change
        if found is None:
            rows.append(dict(r, found=None))
            continue
        # Mapping check: tick k_e has a SYNC at exactly w_e iff it is an exchange tick
        # (bus tick counter k - 1 divisible by sync_period_ticks).
        sync_at_we = any(cid == 0x080 and abs(t - w_e) <= 1000 for (t, cid, _d) in frames)
        mapping_ok = sync_at_we == ((k_e - 1) % a.sync_period_ticks == 0)
        w_q = found[0]
        m_q = m_1 + (w_q - w_boot)
        rows.append(dict(r, found=found[3], node=found[1] - 0x200, total_ms=(m_q - r["t0"]) / 1e6,
                         host_ms=(m_e - r["t0"]) / 1e6, bus_ms=(w_q - w_e) / 1e6,
                         reply_ms=(r["t_reply"] - r["t0"]) / 1e6,
                         grid_ok=((w_q - w_boot) % period_ns == 0) and mapping_ok))

    ok = [x for x in rows if x.get("found")]
    print("c3-teleop --bus canopen --canopen-transport virtual, rt.period_ms %g, "
          "bus.exchange_period_ticks %d, %d slow + %d silent hostile clients, e-stop by %s; "
          "logs: %s" % (a.period_us / 1000.0, a.sync_period_ticks, a.slow, a.silent, a.client, tmp))
    print("trial state    frame            node  T0->frame      T0->RT tick      tick->frame  reply")
    for x in rows:
        if not x.get("found"):
            print("%5d %-8s no frame found (estop exit %s)" % (x["trial"], x["state"], x["rc"]))
            continue
        print("%5d %-8s %-16s %4d  %10.3f ms  %12.3f ms  %8.3f ms  %6.1f ms%s"
              % (x["trial"], x["state"], x["found"], x["node"], x["total_ms"], x["host_ms"],
                 x["bus_ms"], x["reply_ms"], "" if x["grid_ok"] else "  (clock mapping check failed!)"))
    if ok:
        tot = [x["total_ms"] for x in ok]
        kinds = sorted(set(x["found"] for x in ok))
        print("%s estop -> first %s frame: median %.3f ms, max %.3f ms over %d trials "
              "(host part median %.3f ms, bus part median %.3f ms)"
              % (a.client, "/".join(kinds), statistics.median(tot), max(tot), len(ok),
                 statistics.median([x["host_ms"] for x in ok]),
                 statistics.median([x["bus_ms"] for x in ok])))
    hostile_log.close()
    return 0 if ok and len(ok) == len(rows) == a.trials else 1


if __name__ == "__main__":
    sys.exit(main())
