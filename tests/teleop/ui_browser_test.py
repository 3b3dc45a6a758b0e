#!/usr/bin/env python3
"""The operator page in a real browser (issue 12): Debian's chromium, headless, driven through
chromedriver over the W3C WebDriver HTTP protocol, against a live c3-teleop on SimBus. The
page connects and shows the controller's state, its 3D view holds both arms (WebGL under
SwiftShader), the state shown follows a c3-ctl command, actions without the token are
refused and with it taken, the e-stop works without one; screenshots are kept in WORK_DIR.

The page's JS contract it reads: /work/ui-contract/CONTRACT.md (#state, #link, #token,
#estop, button[data-cmd][data-arm], window.c3Status, window.c3LastReply, window.c3ui.view).

Usage: ui_browser_test.py BIN_DIR SOURCE_DIR WORK_DIR   (standard library only)
Deadlines below only bound a hang; wall time is printed, never a pass criterion, except the
page-internal delay from a WebSocket message to the DOM (both ends in the page's own task).
"""
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

BIN, SRC, WORK = (os.path.abspath(a) for a in sys.argv[1:4])
REC = os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")
FAILED = []
# Headless WebGL: ANGLE on SwiftShader (Vulkan on the CPU). Debian's chromium 156 falls back to
# it even without these two flags, but that automatic fallback is deprecated upstream: ask for
# it explicitly (--enable-unsafe-swiftshader is acceptable here: the page is our own).
CHROME_ARGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader",
               "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--disable-extensions",
               "--no-first-run", "--no-default-browser-check", "--mute-audio",
               "--window-size=1400,1800"]
ENGAGED = ("Standby", "Teleop")  # after servo-on; the replayed hands may engage at once


def check(name, ok, detail=""):
    print(("ok   " if ok else "FAIL ") + name + ("" if ok else f": {detail}"), flush=True)
    if not ok:
        FAILED.append(name)
    return ok


def info(text):
    print("     " + text, flush=True)


def wait_until(pred, seconds, every=0.05):
    """Polls pred; the deadline only bounds a hang, it is not asserted."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(every)
    return pred()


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


class WebDriverError(Exception):
    pass


class WebDriver:
    """The few W3C WebDriver endpoints this test needs, over chromedriver's HTTP API."""
    ELEMENT = "element-6066-11e4-a52e-4f735466cecf"

    def __init__(self, driver, chromium, work):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        self.port = s.getsockname()[1]
        s.close()
        self.base = f"http://127.0.0.1:{self.port}"
        self.sid = None
        self.profile = os.path.join(work, "chromium-profile")  # removed by quit()
        shutil.rmtree(self.profile, ignore_errors=True)
        # Its own process group: chromedriver and the browser it starts end together.
        self.proc = subprocess.Popen([driver, f"--port={self.port}",
                                      "--log-path=" + os.path.join(work, "chromedriver.log")],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True)
        try:
            if not wait_until(self._ready, 30, 0.1):
                raise WebDriverError("chromedriver did not answer on port %d" % self.port)
            caps = {"browserName": "chrome",
                    "goog:loggingPrefs": {"browser": "ALL"},
                    "timeouts": {"script": 20000, "pageLoad": 60000, "implicit": 0},
                    "goog:chromeOptions": {"binary": chromium,
                                           "args": CHROME_ARGS + ["--user-data-dir=" + self.profile]}}
            v = self.call("POST", "/session", {"capabilities": {"alwaysMatch": caps}}, timeout=120)
            self.sid = v["sessionId"]
            self.browser = v.get("capabilities", {}).get("browserVersion", "?")
        except BaseException:
            self.quit()
            raise

    def _ready(self):
        try:
            return self.call("GET", "/status", timeout=2).get("ready")
        except (OSError, WebDriverError, ValueError):
            return False

    def call(self, method, path, body=None, timeout=60):
        data = json.dumps(body if body is not None else {}).encode() if method == "POST" else None
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json; charset=utf-8"})
        try:
            with urllib.request.urlopen(req, timeout=timeout) as f:
                out = json.loads(f.read() or b"{}")
        except urllib.error.HTTPError as e:
            try:
                v = json.loads(e.read()).get("value", {})
            except ValueError:
                v = {}
            raise WebDriverError(f"{method} {path}: {v.get('error', e.code)}: "
                                 f"{str(v.get('message', ''))[:400]}") from None
        return out.get("value")

    def s(self, method, path, body=None, timeout=60):
        return self.call(method, f"/session/{self.sid}{path}", body, timeout)

    def go(self, url):
        self.s("POST", "/url", {"url": url}, timeout=90)

    def js(self, script, *args):
        return self.s("POST", "/execute/sync", {"script": script, "args": list(args)})

    def find(self, css):
        return self.s("POST", "/element", {"using": "css selector", "value": css})[self.ELEMENT]

    def click(self, css):
        self.s("POST", f"/element/{self.find(css)}/click")

    def clear(self, css):
        self.s("POST", f"/element/{self.find(css)}/clear")

    def type(self, css, text):
        self.s("POST", f"/element/{self.find(css)}/value", {"text": text})

    def screenshot(self, path):
        png = base64.b64decode(self.s("GET", "/screenshot"))
        with open(path, "wb") as f:
            f.write(png)
        return png

    def full_screenshot(self, path):
        """The whole page beyond the viewport, through chromedriver's DevTools passthrough."""
        cdp = lambda cmd, params: self.s("POST", "/goog/cdp/execute", {"cmd": cmd, "params": params})
        size = cdp("Page.getLayoutMetrics", {})["cssContentSize"]
        shot = cdp("Page.captureScreenshot", {
            "format": "png", "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1}})
        png = base64.b64decode(shot["data"])
        with open(path, "wb") as f:
            f.write(png)
        return png

    def browser_log(self):
        try:
            return self.s("POST", "/se/log", {"type": "browser"}, timeout=10) or []
        except (OSError, WebDriverError):
            return []

    def quit(self):
        if self.sid:
            try:
                self.s("DELETE", "", timeout=20)
            except (OSError, WebDriverError):
                pass
            self.sid = None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        try:  # whatever is left of the browser it started (same process group)
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        if self.proc.poll() is None:
            self.proc.wait(timeout=10)
        shutil.rmtree(self.profile, ignore_errors=True)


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

VIEW = r"""
const v = window.c3ui && window.c3ui.view;
if (!v) return {missing: true};
const group = (g) => !!g && (g.isGroup === true || (typeof THREE !== "undefined" && g instanceof THREE.Group));
const kids = (g) => (g && Array.isArray(g.children)) ? g.children.length : -1;
const arm = (a) => {
  const x = v.arms && v.arms[a];
  return x ? {commanded: !!x.commanded, group: group(x.commanded), children: kids(x.commanded)} : null;
};
return {missing: false, ready: v.ready, error: v.error === undefined ? null : v.error,
        renders: v.renders, left: arm("left"), right: arm("right")};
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


def js_errors(wd):
    return [e.get("message", "") for e in wd.browser_log() if e.get("level") == "SEVERE"]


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
    chromium = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
    driver = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.path.exists("/usr/bin/chromedriver") else None)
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
    gl = wd.js("""const c = document.createElement('canvas'); const g = c.getContext('webgl');
        if (!g) return null; const e = g.getExtension('WEBGL_debug_renderer_info');
        return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER);""")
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
              "window.c3ui.view is missing: scene.js has not set it (CONTRACT.md: "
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
