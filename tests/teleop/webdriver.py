"""Headless Chromium for the operator page's tests (issue 12): a minimal W3C WebDriver client
(standard library only) over Debian's chromedriver, the browser flags that give it WebGL,
and the check/info output the tests share. Used by ui_browser_test.py (the live page) and
report_browser_test.py (report.html from the disk).
"""
import base64
import json
import os
import shutil
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request

FAILED = []  # the names of the checks that failed, in order


# Headless WebGL: ANGLE on SwiftShader (Vulkan on the CPU). Debian's chromium 156 falls back to
# it even without these two flags, but that automatic fallback is deprecated upstream: ask for
# it explicitly (--enable-unsafe-swiftshader is acceptable here: the page is our own).
CHROME_ARGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader",
               "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--disable-extensions",
               "--no-first-run", "--no-default-browser-check", "--mute-audio",
               "--window-size=1400,1800"]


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


class WebDriverError(Exception):
    pass


class WebDriver:
    """The few W3C WebDriver endpoints these tests need, over chromedriver's HTTP API."""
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


# scene.js's window.c3ui.view as plain data (docs/operator.md, "The page's data"): ready, error, renders, and per
# arm whether arms.<arm>.commanded is a THREE.Group with children.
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


def js_errors(wd):
    return [e.get("message", "") for e in wd.browser_log() if e.get("level") == "SEVERE"]


def find_browser():
    """(chromium, chromedriver): their paths, None where missing."""
    chromium = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
    driver = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.path.exists("/usr/bin/chromedriver") else None)
    return chromium, driver


def webgl_renderer(wd):
    """The page's WebGL renderer's name, or None: no WebGL in this browser."""
    return wd.js("""const c = document.createElement('canvas'); const g = c.getContext('webgl');
        if (!g) return null; const e = g.getExtension('WEBGL_debug_renderer_info');
        return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER);""")
