#!/usr/bin/env python3
"""The operator page's server (firmware/c3-teleop/ui_server.hpp) against a live c3-teleop on
SimBus: the page and /status, the status stream over the WebSocket, actions with and without
the token, the e-stop without one, and bad clients (garbage, oversized requests and
messages, more pages than ui.max_clients and more connections than 4 per page, a reader
that never reads), none of which may stop the controller from answering or the e-stop from
working; and (issue 30) another origin or host name refused with 403, the token taken in
the WebSocket's handshake.

Usage: ui_test.py BIN_DIR SOURCE_DIR WORK_DIR   (standard library only)
"""
import base64
import json
import os
import re
import socket
import struct
import subprocess
import sys
import time

BIN, SRC, WORK = sys.argv[1:4]
REC = os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")
FAILED = []


def check(name, ok, detail=""):
    print(("ok   " if ok else "FAIL ") + name + ("" if ok else f": {detail}"))
    if not ok:
        FAILED.append(name)


def wait_until(pred, seconds):
    """Polls pred every 50 ms; the deadline only bounds a hang, it is not asserted."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    return pred()


class Ws:
    """A minimal WebSocket client (RFC 6455): text frames, masked as a client must."""

    def __init__(self, port, path="/ws", rcvbuf=0, origin=None):
        self.s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf:  # before connect, so that the window stays small
            self.s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.s.settimeout(10)
        self.s.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.s.sendall((f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                        "Sec-WebSocket-Version: 13\r\n"
                        + (f"Origin: {origin}\r\n" if origin else "") + "\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.s.recv(1)
            if not chunk:
                raise ConnectionError("closed during the handshake")
            head += chunk
        if b" 101 " not in head.split(b"\r\n")[0]:
            raise ConnectionError(head.decode(errors="replace"))
        self.buf = b""

    def send(self, obj_or_text):
        data = (obj_or_text if isinstance(obj_or_text, str) else json.dumps(obj_or_text)).encode()
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x81])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 65536:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.s.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def _take(self, n):
        while len(self.buf) < n:
            chunk = self.s.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self):
        """The next text message as JSON (its fragments joined); ConnectionError when the
        server closes."""
        message, text = b"", False
        while True:
            b0, b1 = self._take(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._take(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._take(8))[0]
            payload = self._take(n)
            op = b0 & 0x0F
            if op == 8:
                raise ConnectionError("close frame")
            if op == 1:
                message, text = payload, True
            elif op == 0:
                message += payload
            if op in (0, 1) and text and b0 & 0x80:
                return json.loads(message)

    def until(self, pred, seconds=20):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self.recv()
            if pred(m):
                return m
        return None

    def close(self):
        self.s.close()


def http(port, raw):
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(raw)
    out = b""
    try:
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            out += chunk
            if b"\r\n\r\n" in out:
                head, _, body = out.partition(b"\r\n\r\n")
                m = re.search(rb"Content-Length: (\d+)", head, re.I)
                if m and len(body) >= int(m.group(1)):
                    break
    except socket.timeout:
        pass
    s.close()
    return out


def get(port, path, extra=""):
    """A GET of path as a browser on the page's own address sends it (Host: 127.0.0.1:PORT)."""
    return f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n{extra}\r\n".encode()


def ctl(sock, *args):
    p = subprocess.run([os.path.join(BIN, "c3-ctl"), "--socket", sock, *args],
                       capture_output=True, text=True, timeout=30)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        return {"ok": False, "raw": p.stdout + p.stderr}


def main():
    os.makedirs(WORK, exist_ok=True)
    cfg = os.path.join(WORK, "ui.toml")
    with open(cfg, "w") as f:
        f.write("[rt]\nperiod_ms = 1.0\nslip_max_consecutive = 1000\nslip_max_per_second = 100000\n"
                "feedback_timeout_ms = 200.0\n[bus]\nexchange_period_ticks = 3\n"
                "[input.replay]\nloop = true\n"
                '[ui]\nlisten = "127.0.0.1:0"\nmax_clients = 4\nslow_reader_ms = 300\n'
                "max_message_bytes = 1024\n")
    sock = os.path.join(WORK, "ui.sock")
    out = open(os.path.join(WORK, "teleop.out"), "w+")
    teleop = subprocess.Popen([os.path.join(BIN, "c3-teleop"), "--config", cfg, "--bus", "sim",
                               "--input", "replay:" + REC, "--control-socket", sock,
                               "--duration", "240"], stdout=out, stderr=subprocess.STDOUT)
    try:
        run(out, sock)
    finally:
        teleop.terminate()
        rc = teleop.wait(timeout=60)
        check("c3-teleop ends with exit 0 after SIGTERM (the e-stop was reset)", rc == 0, rc)
    listen_cases()
    return 1 if FAILED else 0


def short_run(name, listen):
    """A c3-teleop with ui.listen = listen, its output once its control socket answers."""
    cfg = os.path.join(WORK, name + ".toml")
    with open(cfg, "w") as f:
        f.write(f'[ui]\nlisten = "{listen}"\n')
    sock = os.path.join(WORK, name + ".sock")
    path = os.path.join(WORK, name + ".out")
    with open(path, "w") as out:
        p = subprocess.Popen([os.path.join(BIN, "c3-teleop"), "--config", cfg, "--bus", "mock",
                              "--input", "replay:" + REC, "--control-socket", sock,
                              "--duration", "60"], stdout=out, stderr=subprocess.STDOUT)
        up = wait_until(lambda: ctl(sock, "status").get("ok"), 30)
        p.terminate()
        p.wait(timeout=60)
    return up, open(path).read()


def listen_cases():
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    up, text = short_run("taken", f"127.0.0.1:{taken.getsockname()[1]}")
    taken.close()
    check("a page that cannot listen: the controller runs on without it", up, text[-300:])
    check("... and says so loudly", "WARNING: no operator page" in text, text[-300:])
    up, text = short_run("anywhere", "0.0.0.0:0")
    check("a page on every address: said loudly at start-up",
          up and "WARNING: the operator page listens on 0.0.0.0:0" in text, text[-300:])


def started(out):
    out.seek(0)
    m = re.search(r"operator page http://127\.0\.0\.1:(\d+)/ \(action token ([0-9a-f]+)\)", out.read())
    return (int(m.group(1)), m.group(2)) if m else None


def run(out, sock):
    got = wait_until(lambda: started(out), 30)
    check("start-up prints the page's address and the action token", got is not None)
    if not got:
        return
    port, token = got
    page = http(port, get(port, "/"))
    check("GET / serves the page, with its e-stop", b" 200 " in page.split(b"\r\n")[0] and b"E-STOP" in page)
    st = http(port, get(port, "/status"))
    body = st.partition(b"\r\n\r\n")[2]
    check("GET /status: the controller's status as JSON", json.loads(body).get("state") == "ServoOff", body[:200])

    ws = Ws(port)
    first = ws.recv()
    check("the WebSocket's first message is the cell's model, both arms in it",
          "model" in first and set(first["model"]["arms"]) == {"left", "right"}, str(first)[:200])
    m = ws.until(lambda m: "status" in m)
    check("the WebSocket pushes the status", m is not None and m["status"]["state"] == "ServoOff")
    sc = m and m.get("scene")
    check("... with the scene: 7 link points per arm, commanded and measured",
          sc is not None and all(len(sc["arms"][a][k]) == 7 for a in ("left", "right")
                                 for k in ("cmd_points", "act_points")), str(sc)[:200])
    check("... and the closest pair at the supervisor's distance (at rest: the same tick's)",
          sc is not None and abs(sc["closest"]["distance_m"] - m["status"]["min_arm_distance_m"]) < 5e-4,
          sc and (sc["closest"], m["status"]["min_arm_distance_m"]))
    for path, kind in (("/console.js", b"javascript"), ("/style.css", b"text/css"), ("/model", b"json")):
        r = http(port, get(port, path))
        check(f"GET {path}: served", b" 200 " in r.split(b"\r\n")[0] and kind in r.partition(b"\r\n\r\n")[0], r[:120])
    r = http(port, get(port, "/../etc/passwd"))
    check("GET of a file the page does not have: 404", b" 404 " in r.split(b"\r\n")[0], r[:120])
    # Issue 30: another origin's page, a rebound name: 403, never upgraded; the token in the
    # handshake (as the page sends it from #token=T) is a page like any other.
    try:
        Ws(port, origin="http://evil.example")
        refused = ""
    except ConnectionError as e:
        refused = str(e)
    check("a WebSocket from another origin: 403, not upgraded", " 403 " in refused, refused[:80])
    r = http(port, b"GET /status HTTP/1.1\r\nHost: evil.example\r\n\r\n")
    check("GET /status for another host name (DNS rebinding): 403", b" 403 " in r.split(b"\r\n")[0], r[:80])
    own = Ws(port, path="/ws?token=" + token, origin=f"http://127.0.0.1:{port}")
    check("the page's own origin with the token in the handshake: upgraded, the model first",
          "model" in own.recv())
    own.close()
    ws.send({"id": 1, "cmd": "servo-on", "arm": "left"})
    r = ws.until(lambda m: m.get("id") == 1)
    check("servo-on without the token: refused", r and not r["reply"]["ok"] and "token" in r["reply"]["error"], r)
    check("... and nothing happened", ctl(sock, "status").get("state") == "ServoOff")
    ws.send({"id": 2, "cmd": "servo-on", "arm": "both", "token": "0" * len(token)})
    r = ws.until(lambda m: m.get("id") == 2)
    check("servo-on with a wrong token: refused", r and not r["reply"]["ok"], r)
    ws.send({"id": 3, "cmd": "servo-on", "arm": "both", "token": token})
    r = ws.until(lambda m: m.get("id") == 3)
    check("servo-on with the token: the RT task's verdict, accepted", r and r["reply"]["ok"], r)
    m = ws.until(lambda m: "status" in m and m["status"]["state"] == "Standby")
    check("the page's status follows: Standby", m is not None)
    for bad, what in (("not json", "garbage"), ({"cmd": "inject-fault", "token": token}, "a command the page has not"),
                      ({"id": 9, "cmd": "servo-on", "arm": "middle", "token": token}, "a bad arm")):
        ws.send(bad)
        r = ws.until(lambda m: "reply" in m)
        check(f"a message with {what}: an error reply", r and not r["reply"]["ok"], r)
    r = ctl(sock, "servo-off", "left")
    m = ws.until(lambda m: "status" in m and m["status"]["arms"]["left"]["activity"] == "off")
    check("the page's status follows a c3-ctl command (servo-off left)", r.get("ok") and m is not None, r)

    # Bad clients: none of them may keep the controller or the e-stop from answering.
    hogs = []
    r = http(port, b"\x16\x03\x01garbage that is no HTTP\r\n\r\n")
    check("garbage on the HTTP port: 400", b" 400 " in r.split(b"\r\n")[0], r[:80])
    r = http(port, get(port, "/", "X-Big: " + "a" * 5000 + "\r\n"))
    check("a header over ui.max_message_bytes: 400", b" 400 " in r.split(b"\r\n")[0], r[:80])
    big = Ws(port)
    big.send({"id": 10, "cmd": "estop", "pad": "x" * 2000})
    try:
        big.until(lambda m: m.get("id") == 10, 10)
        closed = False
    except (ConnectionError, OSError):
        closed = True
    check("a WebSocket message over ui.max_message_bytes: the connection closed, nothing done", closed)
    check("... the controller did not take it as an e-stop", ctl(sock, "status").get("state") == "Standby")
    slow = Ws(port, rcvbuf=4096)  # never reads: the server drops its frames, then closes it
    hogs.append(slow)
    pages = [Ws(port), Ws(port)]  # with ws and slow: ui.max_clients (4) pages open
    try:
        Ws(port)
        refused = ""
    except ConnectionError as e:
        refused = str(e)
    check("a page beyond ui.max_clients: refused (503)", " 503 " in refused, refused[:80])
    hogs.extend(p.s for p in pages)
    for _ in range(4 * 4 + 2):  # more than 4 HTTP connections per page: the idlest closed
        try:
            hogs.append(socket.create_connection(("127.0.0.1", port), timeout=5))
        except OSError:
            pass
    # The page already open keeps its stream, the control socket answers.
    check("with the server full, the open page still gets the status", ws.until(lambda m: "status" in m) is not None)
    check("... and c3-ctl still answers", ctl(sock, "status").get("ok") is True)
    # The page too many (1); the 18 idle connections, over half of 4 per page from one
    # address, closed the oldest of their own to make room.
    m = ws.until(lambda m: "server" in m and m["server"]["refused_full"] >= 1
                 and m["server"]["evicted"] >= 10)
    check("... the connections beyond their share closed the idlest", m is not None, m and m["server"])
    for h in hogs[1:]:
        h.close()
    # The slow reader: once its buffers are full, its frames are dropped and after
    # ui.slow_reader_ms it is closed (the deadline only bounds a hang).
    m = ws.until(lambda m: "server" in m and m["server"]["slow_closed"] >= 1, 120)
    check("the reader that never reads: its frames dropped, then closed",
          m is not None and m["server"]["frames_dropped"] >= 1, m and m["server"])
    check("... the other origin and host counted apart",
          m is not None and m["server"]["refused_origin"] == 1 and m["server"]["refused_host"] == 1,
          m and m["server"])
    check("... the bad requests and messages counted",
          m is not None and m["server"]["bad_requests"] >= 2 and m["server"]["bad_messages"] >= 4
          and m["server"]["refused_token"] == 2, m and m["server"])
    ws.send({"id": 20, "cmd": "estop"})
    r = ws.until(lambda m: m.get("id") == 20)
    check("the e-stop from the page without a token: taken", r and r["reply"]["ok"], r)
    m = ws.until(lambda m: "status" in m and m["status"]["state"] == "Fault")
    check("... the controller is in Fault (estop)", m is not None and m["status"]["last_fault"] == "estop", m and m["status"]["last_fault"])
    ws.send({"id": 21, "cmd": "reset", "token": token})
    r = ws.until(lambda m: m.get("id") == 21)
    check("reset with the token", r and r["reply"]["ok"], r)
    slow.close()
    ws.close()


if __name__ == "__main__":
    sys.exit(main())
