#!/usr/bin/env python3
"""The operator page in a real browser (issue 12): Debian's chromium, headless, driven through
chromedriver over the W3C WebDriver HTTP protocol, against a live c3-teleop on SimBus. The
page connects and shows the controller's state, its 3D view holds both arms (WebGL under
SwiftShader), the state shown follows a c3-ctl command, actions without the token are
refused and with it taken, the e-stop works without one; screenshots are kept in WORK_DIR.

The page's JS contract it reads: docs/operator.md, "The page's data" (#state, #link, #token,
#estop, button[data-cmd][data-arm], window.c3Status, window.c3LastReply, window.c3ui.view).

Usage: ui_browser_test.py BIN_DIR SOURCE_DIR WORK_DIR   (standard library only)
Deadlines below only bound a hang; wall time is printed, never a pass criterion, except the
page-internal delay from a WebSocket message to the DOM (both ends in the page's own task).
"""
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time

from webdriver import (CHROME_ARGS, FAILED, VIEW, WebDriver, WebDriverError, check, find_browser,
                       info, js_errors, wait_until, webgl_renderer)

BIN, SRC, WORK = (os.path.abspath(a) for a in sys.argv[1:4])
REC = os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")
ENGAGED = ("Standby", "Teleop")  # after servo-on; the replayed hands may engage at once


def ctl(sock, *args):
    p = subprocess.run([os.path.join(BIN, "c3-ctl"), "--socket", sock, *args],
                       capture_output=True, text=True, timeout=30)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        return {"ok": False, "raw": p.stdout + p.stderr}


def control_status(sock, timeout=2.0):
    """`status` over the control socket in-process (what c3-ctl sends: one line, one JSON
    reply line): cheap enough to poll every few ms. None when there is no answer."""
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(timeout)
            s.connect(sock)
            s.sendall(b"status\n")
            buf = b""
            while b"\n" not in buf:
                chunk = s.recv(65536)
                if not chunk:
                    break
                buf += chunk
        r = json.loads(buf.split(b"\n")[0])
        return None if r.get("busy") else r
    except (OSError, ValueError):
        return None


class StatePoller(threading.Thread):
    """Polls the controller's state until it differs from `start`: `at` is the monotonic
    time it was first seen changed (late by at most one poll)."""

    def __init__(self, sock, start, seconds=15.0):
        super().__init__(daemon=True)
        self.sock, self.start_state, self.seconds = sock, start, seconds
        self.at, self.state, self.polls = None, None, 0

    def run(self):
        end = time.monotonic() + self.seconds
        while time.monotonic() < end:
            r = control_status(self.sock)
            t = time.monotonic()
            self.polls += 1
            if r and r.get("state") not in (None, self.start_state):
                self.at, self.state = t, r["state"]
                return
            time.sleep(0.002)


# Installed in the page once it is live: records when #state's text changes (a
# MutationObserver: performance.now() right after the DOM changed) and, if console.js's
# socket is reachable (the global `ws`, not part of the contract), when the status
# messages that carry a new state arrived (the event's timeStamp, same clock).
OBSERVE = r"""
if (!window.__c3t) {
  const t = window.__c3t = {changes: [], recv: [], last: null, lastRecv: null, wsHooked: false};
  const el = document.getElementById("state");
  t.last = el.textContent;
  new MutationObserver(() => {
    const s = el.textContent;
    if (s !== t.last) { t.last = s; t.changes.push({t: performance.now(), text: s}); }
  }).observe(el, {childList: true, characterData: true, subtree: true});
  try {
    if (typeof ws !== "undefined" && ws instanceof WebSocket) {
      ws.addEventListener("message", (ev) => {
        let m = null;
        try { m = JSON.parse(ev.data); } catch (e) { return; }
        if (m && m.status && m.status.state !== t.lastRecv) {
          t.lastRecv = m.status.state;
          t.recv.push({ts: ev.timeStamp, state: m.status.state});
        }
      });
      t.wsHooked = true;
    }
  } catch (e) {}
}
return window.__c3t.wsHooked;
"""

class Clock:
    """Maps the page's performance.now() (ms) onto time.monotonic() (s): the offset from the
    quickest of a few round trips; `err` bounds its error (half that round trip)."""

    def __init__(self, wd):
        best = None
        for _ in range(7):
            t0 = time.monotonic()
            p = wd.js("return performance.now();")
            t1 = time.monotonic()
            if best is None or t1 - t0 < best[0]:
                best = (t1 - t0, p / 1000.0 - (t0 + t1) / 2)
        self.err, self.offset = best[0] / 2, best[1]

    def mono(self, page_ms):
        return page_ms / 1000.0 - self.offset


def page_changes(wd):
    return wd.js("return window.__c3t ? {changes: window.__c3t.changes, recv: window.__c3t.recv} : null;")


def follow(wd, clock, wanted, seconds=10.0, since_ms=0.0):
    """Waits (bounded) for the page's #state to change to one of `wanted` after page time
    since_ms; returns (state, its display time as monotonic, the page-internal delay from
    the status message to the DOM in ms or None), or None."""
    def seen():
        c = page_changes(wd)
        if not c:
            return None
        for ch in c["changes"]:
            if ch["t"] >= since_ms and ch["text"] in wanted:
                recv = [r for r in c["recv"] if r["state"] == ch["text"] and r["ts"] >= since_ms]
                internal = ch["t"] - recv[0]["ts"] if recv else None
                return ch["text"], clock.mono(ch["t"]), internal
        return None
    return wait_until(seen, seconds, 0.01)


def started(out):
    out.seek(0)
    m = re.search(r"operator page http://127\.0\.0\.1:(\d+)/ \(action token ([0-9a-f]+)\)", out.read())
    return (int(m.group(1)), m.group(2)) if m else None


def activity(st, arm):
    return ((st or {}).get("arms") or {}).get(arm, {}).get("activity")


def last_reply_id(wd):
    return wd.js("return window.c3LastReply ? window.c3LastReply.id : null;")


def next_reply(wd, after_id, seconds=10.0):
    return wait_until(lambda: wd.js(
        "const r = window.c3LastReply; return r && r.id !== arguments[0] ? r : null;", after_id),
        seconds, 0.02)


def main():
    t_start = time.monotonic()
    os.makedirs(WORK, exist_ok=True)
    chromium, driver = find_browser()
    if not chromium or not driver:
        check("chromium and chromedriver are installed", False,
              f"chromium: {chromium or 'missing'}, chromedriver: {driver or 'missing'}; "
              "run scripts/setup.sh (it installs the packages chromium and chromium-driver)")
        return 1
    cfg = os.path.join(WORK, "ui-browser.toml")
    with open(cfg, "w") as f:  # loose slip budgets: a browser shares these two cores
        f.write("[rt]\nperiod_ms = 1.0\nslip_max_consecutive = 1000\nslip_max_per_second = 100000\n"
                "feedback_timeout_ms = 200.0\n[bus]\nexchange_period_ticks = 3\n"
                "[input.replay]\nloop = true\n"
                '[ui]\nlisten = "127.0.0.1:0"\n')
    sock = os.path.join(WORK, "b.sock")
    out = open(os.path.join(WORK, "teleop.out"), "w+")
    teleop = subprocess.Popen([os.path.join(BIN, "c3-teleop"), "--config", cfg, "--bus", "sim",
                               "--input", "replay:" + REC, "--control-socket", sock,
                               "--duration", "120"], stdout=out, stderr=subprocess.STDOUT)
    wd = None
    try:
        wait_until(lambda: started(out) or teleop.poll() is not None, 60)
        got = started(out)
        if check("start-up prints the page's address and the action token", got is not None,
                 open(os.path.join(WORK, "teleop.out")).read()[-400:]):
            try:
                wd = WebDriver(driver, chromium, WORK)
                info(f"chromium {wd.browser} headless, args {' '.join(CHROME_ARGS)}")
                run(wd, got, sock)
            except (WebDriverError, OSError, KeyError, TypeError) as e:
                check("the browser session", False, f"{type(e).__name__}: {e}")
    finally:
        if wd:
            wd.quit()
        if teleop.poll() is None:
            if ctl(sock, "status").get("state") == "Fault":
                ctl(sock, "reset")  # a failed run may have left the e-stop in
            teleop.terminate()
            try:
                rc = teleop.wait(timeout=60)
            except subprocess.TimeoutExpired:
                teleop.kill()
                rc = teleop.wait()
        else:
            rc = teleop.returncode
        out.close()
        check("c3-teleop ends with exit 0 after SIGTERM (the e-stop was reset)", rc == 0,
              f"exit {rc}; {WORK}/teleop.out")
    info(f"total {time.monotonic() - t_start:.1f} s")
    return 1 if FAILED else 0


def run(wd, got, sock):
    port, token = got
    wd.go(f"http://127.0.0.1:{port}/")
    gl = webgl_renderer(wd)
    check("the headless browser has WebGL (for the 3D view)", gl is not None,
          f"getContext('webgl') is null with {CHROME_ARGS}")
    if gl:
        info(f"WebGL renderer: {gl}")
    text = lambda css: wd.js("const e = document.querySelector(arguments[0]); return e ? e.textContent : null;", css)
    check("the page connects: #link says live", wait_until(lambda: text("#link") == "live", 30, 0.1),
          text("#link"))
    check("#state shows ServoOff", wait_until(lambda: text("#state") == "ServoOff", 30, 0.1),
          text("#state"))

    # The 3D view (scene.js): both arms in the scene, drawn.
    v = wait_until(lambda: (lambda v: v if v["missing"] is False and v["ready"] is True
                            and (v["renders"] or 0) > 0 else None)(wd.js(VIEW)), 30, 0.2) or wd.js(VIEW)
    if v["missing"]:
        check("the 3D view: window.c3ui.view is set", False,
              "window.c3ui.view is missing: scene.js has not set it (docs/operator.md, The page's data: "
              "{ready, error, arms.{left,right}.{commanded,measured,target}, drawn(), renders})")
    else:
        check("the 3D view is ready (window.c3ui.view.ready === true)", v["ready"] is True,
              f"ready {v['ready']!r}, error {v['error']!r}")
        for arm in ("left", "right"):
            a = v[arm]
            check(f"the 3D view holds the {arm} arm (arms.{arm}.commanded: a Group with children)",
                  a is not None and a["commanded"] and a["group"] and a["children"] > 0, a)
        check("the 3D view has rendered (renders > 0)",
              isinstance(v["renders"], (int, float)) and v["renders"] > 0, v["renders"])

    # The state shown follows a c3-ctl command. Timestamps: the controller's own change is
    # polled on the control socket, the page's from a MutationObserver on #state, both put on
    # time.monotonic() (the page's clock through `Clock`).
    hooked = wd.js(OBSERVE)
    clock = Clock(wd)
    since = wd.js("return performance.now();")
    poller = StatePoller(sock, "ServoOff")
    poller.start()
    t_cmd = time.monotonic()
    r = ctl(sock, "servo-on")
    t_ret = time.monotonic()
    check("c3-ctl servo-on: accepted", r.get("ok") is True, r)
    f = follow(wd, clock, ENGAGED, 10.0, since)
    poller.join(timeout=20)
    check("the page's #state follows c3-ctl servo-on (Standby or Teleop, within a 10 s bound)",
          f is not None, f"#state {text('#state')!r}")
    if f:
        state, shown, internal = f
        info(f"servo-on -> page shows {state}: {1e3 * (shown - t_ret):.1f} ms after c3-ctl returned "
             f"({1e3 * (shown - t_cmd):.1f} ms after it started; clock error +-{1e3 * clock.err:.1f} ms)")
        if poller.at is not None:
            info(f"controller changed to {poller.state} (control socket, {poller.polls} polls) "
                 f"{1e3 * (poller.at - t_ret):.1f} ms after c3-ctl returned; the page showed "
                 f"{state} {1e3 * (shown - poller.at):.1f} ms after that (issue 12: within 200 ms)")
        if internal is not None:
            info(f"page-internal: status message -> #state in the DOM: {internal:.2f} ms")
        elif not hooked:
            info("page-internal delay not measured (console.js's socket not reachable as `ws`)")
    internals = [f[2]] if f and f[2] is not None else []

    # Screenshots, the arms engaged.
    shot = os.path.join(WORK, "operator-page.png")
    png = wd.screenshot(shot)
    check("a screenshot of the page (PNG)", png[:8] == b"\x89PNG\r\n\x1a\n", png[:16])
    info(f"screenshot: {shot}")
    full = os.path.join(WORK, "operator-page-full.png")
    try:
        png = wd.full_screenshot(full)
        check("a full-page screenshot (PNG)", png[:8] == b"\x89PNG\r\n\x1a\n", png[:16])
        info(f"full-page screenshot: {full}")
    except (WebDriverError, KeyError) as e:
        info(f"no full-page screenshot: {e}")

    # An action without the token: refused, nothing done.
    wd.clear("#token")
    before = last_reply_id(wd)
    wd.click('button[data-cmd="servo-off"][data-arm="both"]')
    rep = next_reply(wd, before)
    check("servo-off (both) from the page without the token: refused, the error names the token",
          rep is not None and rep["reply"]["ok"] is False and "token" in rep["reply"].get("error", ""),
          rep)
    st = control_status(sock) or ctl(sock, "status")
    check("... and nothing happened (c3-ctl status: still engaged, no arm off)",
          st.get("state") in ENGAGED and all(activity(st, a) not in (None, "off") for a in ("left", "right")),
          (st.get("state"), activity(st, "left"), activity(st, "right")))

    # With the token typed in: taken.
    wd.type("#token", token)
    before = last_reply_id(wd)
    wd.click('button[data-cmd="servo-off"][data-arm="left"]')
    rep = next_reply(wd, before)
    check("servo-off left from the page with the token: accepted",
          rep is not None and rep["reply"]["ok"] is True, rep)
    st = wait_until(lambda: (lambda s: s if activity(s, "left") == "off" else None)(
        control_status(sock)), 10) or ctl(sock, "status")
    check("... c3-ctl status: the left arm is off, the right one is not",
          activity(st, "left") == "off" and activity(st, "right") not in (None, "off"),
          (activity(st, "left"), activity(st, "right")))
    check("... and the page's status shows it",
          wait_until(lambda: wd.js("return window.c3Status && window.c3Status.arms.left.activity;") == "off", 10))

    # The e-stop: no token needed.
    wd.clear("#token")
    before = last_reply_id(wd)
    since = wd.js("return performance.now();")
    t_cmd = time.monotonic()
    wd.click("#estop")
    t_ret = time.monotonic()
    rep = next_reply(wd, before)
    check("the e-stop from the page, the token field empty: taken",
          rep is not None and rep["reply"]["ok"] is True, rep)
    st = wait_until(lambda: (lambda s: s if s and s.get("state") == "Fault" else None)(
        control_status(sock)), 10) or ctl(sock, "status")
    check("... c3-ctl status: Fault (estop)", st.get("state") == "Fault" and st.get("last_fault") == "estop",
          (st.get("state"), st.get("last_fault")))
    f = follow(wd, clock, ("Fault",), 10.0, since)
    check("... and the page shows Fault", f is not None, f"#state {text('#state')!r}")
    if f:
        info(f"e-stop click -> page shows Fault: {1e3 * (f[1] - t_cmd):.1f} ms after the click was sent "
             f"({1e3 * (f[1] - t_ret):.1f} ms after WebDriver returned)")
        if f[2] is not None:
            info(f"page-internal: status message -> #state in the DOM: {f[2]:.2f} ms")
            internals.append(f[2])
    if internals:  # the quicker of the two: one stall of a loaded machine does not fail it
        check("the page puts a new state into the DOM within 100 ms of its status message",
              min(internals) < 100.0, f"{internals} ms")

    r = ctl(sock, "reset")
    st = wait_until(lambda: (lambda s: s if s and s.get("state") == "ServoOff" else None)(
        control_status(sock)), 10) or {}
    check("c3-ctl reset: back to ServoOff", r.get("ok") is True and st.get("state") == "ServoOff",
          (r, st.get("state")))
    for line in js_errors(wd)[:10]:  # printed, not judged (a missing favicon is one)
        info("page console: " + line[:300])


if __name__ == "__main__":
    sys.exit(main())
