#!/usr/bin/env python3
"""Hostile local clients of a c3-teleop control socket (issue 15 item 1).

  hostile_clients.py SOCKET [--slow N] [--silent M] [--seconds T]

Keeps N slow clients (one byte of "status" every 0.9 s, never the newline) and M silent
clients (connect, send nothing) connected for T seconds. A connection the server closes
(deadline, eviction) is reopened at once, so the pressure stays on for the whole time.
Prints "ready N+M" on stdout once every client has connected the first time, then counts
at the end ("reconnects K"). Used by tests/teleop/cli_test.sh and scripts/estop_latency.py.
"""
import argparse
import os
import selectors
import socket
import sys
import time

SLOW_PERIOD_S = 0.9
DRIBBLE = b"status"


def connect(path):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(2.0)
    s.connect(path)
    s.setblocking(False)
    return s


def run(path, n_slow, n_silent, seconds, out=sys.stdout):
    sel = selectors.DefaultSelector()
    clients = {}  # socket -> [kind, next_send_time, bytes_sent]
    reconnects = 0

    def add(kind):
        try:
            s = connect(path)
        except OSError:
            return False
        clients[s] = [kind, time.monotonic() + SLOW_PERIOD_S, 0]
        sel.register(s, selectors.EVENT_READ)
        return True

    for _ in range(n_slow):
        add("slow")
    for _ in range(n_silent):
        add("silent")
    print("ready %d" % len(clients), file=out, flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for key, _ in sel.select(timeout=0.05):
            s = key.fileobj
            try:
                data = s.recv(4096)
            except OSError:
                data = b""
            if not data or b"\n" in data:
                # The server answered (an error: timeout, eviction) or closed: reopen.
                kind = clients.pop(s)[0]
                sel.unregister(s)
                s.close()
                reconnects += 1
                add(kind)
        now = time.monotonic()
        for s, st in list(clients.items()):
            if st[0] == "slow" and now >= st[1]:
                st[1] = now + SLOW_PERIOD_S
                try:
                    s.send(DRIBBLE[st[2] % len(DRIBBLE):][:1])
                    st[2] += 1
                except OSError:
                    pass
        # Keep the count up if a reconnect failed.
        while len(clients) < n_slow + n_silent and time.monotonic() < end:
            if not add("silent"):
                break
    for s in clients:
        s.close()
    print("reconnects %d" % reconnects, file=out, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("socket")
    ap.add_argument("--slow", type=int, default=1)
    ap.add_argument("--silent", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    if not os.path.exists(a.socket):
        print("no socket at %s" % a.socket, file=sys.stderr)
        return 3
    run(a.socket, a.slow, a.silent, a.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
