#!/usr/bin/env python3
"""report.html in a real browser (issue 12 item 4): `c3-teleop --report` on the bundled
three-claps recording, then the file opened from the disk (file://, no server) in Debian's
chromium, headless, through chromedriver (webdriver.py). Its 3D view (scene.js, WebGL under
SwiftShader) holds both arms; seeking the timeline to another frame moves the arms drawn to
that frame's key points and the state shown to its state; a scrub back in time leaves the
charts (charts.js) with the frames up to the time shown only; play advances the frames. A
second report with ui.three_js_file unreadable: c3-teleop warns (exit 0) and the page says
so and plays without its 3D view. Screenshots in WORK_DIR.

The contracts it reads: docs/operator.md, "The page's data" (window.c3ui.view, window.c3ui.charts)
and player.js's window.c3report = {frames, index, error, seek(k)}, #timeline, #play, #t,
#state; the data in <script type="application/json" id="c3-report">.

Usage: report_browser_test.py BIN_DIR SOURCE_DIR WORK_DIR   (standard library only)
Deadlines only bound a hang; wall times are printed, never a pass criterion.
"""
import json
import math
import os
import shutil
import subprocess
import sys
import time

from webdriver import (CHROME_ARGS, FAILED, VIEW, WebDriver, WebDriverError, check, find_browser,
                       info, js_errors, wait_until, webgl_renderer)

BIN, SRC, WORK = (os.path.abspath(a) for a in sys.argv[1:4])
REC = os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")
DATA_TAG = '<script type="application/json" id="c3-report">'


def make_report(name, extra_toml=""):
    """Starts c3-teleop --report WORK/name (no sweep, no plots: report.html is the subject);
    returns (process, report dir, stderr path)."""
    rep = os.path.join(WORK, name)
    shutil.rmtree(rep, ignore_errors=True)  # no report.html of an earlier run to pass with
    cfg = os.path.join(WORK, name + ".toml")
    with open(cfg, "w") as f:
        f.write("[report]\nsweep = false\n" + extra_toml)
    err = os.path.join(WORK, name + ".err")
    p = subprocess.Popen([os.path.join(BIN, "c3-teleop"), "--config", cfg, "--bus", "sim",
                          "--input", "replay:" + REC, "--report", rep, "--no-plots"],
                         stdout=subprocess.DEVNULL, stderr=open(err, "w"))
    return p, rep, err


def page_data(rep):
    """The data element of rep/report.html, parsed (the last one: player.js's comment names it)."""
    with open(os.path.join(rep, "report.html"), encoding="utf-8") as f:
        html = f.read()
    i = html.rindex(DATA_TAG) + len(DATA_TAG)
    return json.loads(html[i:html.index("</script>", i)]), html


def check_data(rep, data):
    """The frames: one per 1/ui.rate_hz of the run's time (report.json's ticks), in order."""
    with open(os.path.join(rep, "report.json")) as f:
        r = json.load(f)
    frames, rate = data["frames"], data["model"]["rate_hz"]
    run_s = (r["simulated_ticks"] - 1) * r["rt_period_us"] * 1e-6
    want = math.floor(run_s * rate + 1e-9) + 1
    check(f"report.html: a frame per 1/{rate:g} s of the run ({run_s:.4f} s: {want} frames)",
          abs(len(frames) - want) <= 1, f"{len(frames)} frames")
    dts = [b["t_s"] - a["t_s"] for a, b in zip(frames, frames[1:])]
    check("... in time order, 1/rate_hz apart (within a tick)",
          dts and all(abs(dt - 1 / rate) <= r["rt_period_us"] * 1e-6 + 1e-4 for dt in dts),
          (min(dts), max(dts)) if dts else "no frames")
    states = {f["state"] for f in frames}
    check("... with the controller's states (ServoOff, Standby, Teleop)",
          {"ServoOff", "Standby", "Teleop"} <= states, states)
    return frames


def spread(a, b):
    """The largest distance [m] between matching key points of two arm poses."""
    return max(math.dist(p, q) for p, q in zip(a, b))


SEEK_BY_INPUT = r"""
const tl = document.getElementById("timeline");
tl.value = String(arguments[0]);
tl.dispatchEvent(new Event("input", {bubbles: true}));
return window.c3report.index;
"""
SHOWN = r"""
const ch = window.c3ui.charts;
return {index: window.c3report.index, state: document.getElementById("state").textContent,
        t: document.getElementById("t").textContent,
        left: window.c3ui.view.drawn("left", "cmd"), right: window.c3ui.view.drawn("right", "cmd"),
        trail: ch ? ch.trail("left", "q1q2") : null, samples: ch ? ch.samples : null};
"""


def check_shown(wd, frames, k, how):
    s = wd.js(SHOWN)
    f = frames[k]
    check(f"{how} frame {k}: c3report.index follows", s["index"] == k, s["index"])
    check(f"... #state shows the frame's state ({f['state']})", s["state"] == f["state"], s["state"])
    check(f"... #t shows its time ({f['t_s']:.3f} s)", f"{f['t_s']:.3f} s" in (s["t"] or ""), s["t"])
    for arm in ("left", "right"):
        want = f["scene"]["arms"][arm]["cmd_points"]
        check(f"... the {arm} arm drawn at the frame's key points",
              s[arm] is not None and spread(s[arm], want) < 1e-9, (s[arm], want))
    # charts.js: the left arm's (q1, q2) trail ends at this frame, holding nothing later.
    q = f["scene"]["arms"]["left"]["q_cmd_deg"]
    tr = s["trail"] or []
    check("... the zone map's trail ends at the frame's joints",
          tr and abs(tr[-1][0] - q[0]) < 1e-9 and abs(tr[-1][1] - q[1]) < 1e-9,
          (tr[-1:] if tr else None, q[:2]))
    return s


def play_report(wd, rep, frames):
    """The full report: 3D view, seeks by the range input and by c3report.seek, play."""
    url = "file://" + os.path.join(rep, "report.html")
    t0 = time.monotonic()
    wd.go(url)
    gl = webgl_renderer(wd)
    check("the headless browser has WebGL (for the 3D view)", gl is not None, CHROME_ARGS)
    v = wait_until(lambda: (lambda v: v if v["ready"] is True and (v["renders"] or 0) > 0 else None)(
        wd.js(VIEW)), 60, 0.2) or wd.js(VIEW)
    info(f"{url}: loaded and drawn in {time.monotonic() - t0:.1f} s (WebGL: {gl})")
    check("the 3D view is ready (window.c3ui.view.ready)", not v["missing"] and v["ready"] is True,
          v)
    for arm in ("left", "right"):
        a = v.get(arm)
        check(f"the 3D view holds the {arm} arm (a Group with children)",
              a is not None and a["group"] and a["children"] > 0, a)
    n = wd.js("return window.c3report && window.c3report.frames;")
    check(f"window.c3report.frames is the data's {len(frames)} frames", n == len(frames), n)
    check_shown(wd, frames, 0, "at load,")

    # Two Teleop frames far apart (the arms moved between them), then one in another state.
    teleop = [k for k, f in enumerate(frames) if f["state"] == "Teleop"]
    k1 = teleop[len(teleop) // 4]
    pose = lambda k: frames[k]["scene"]["arms"]["left"]["cmd_points"]
    k2 = max(teleop, key=lambda k: spread(pose(k), pose(k1)))
    k1, k2 = min(k1, k2), max(k1, k2)  # k2 first, then back in time to k1
    k3 = next(k for k in range(len(frames) - 1, -1, -1) if frames[k]["state"] != "Teleop")
    info(f"seeking to frames {k1} and {k2} (Teleop, {1e3 * spread(pose(k1), pose(k2)):.0f} mm apart "
         f"at the left arm's key points) and {k3} ({frames[k3]['state']})")
    t = time.monotonic()
    wd.js(SEEK_BY_INPUT, k2)
    info(f"seek by the range input: {1e3 * (time.monotonic() - t):.0f} ms (WebDriver round trip)")
    a = check_shown(wd, frames, k2, "#timeline input to")
    wd.js("window.c3report.seek(arguments[0]);", k1)  # back in time: the charts start afresh
    b = check_shown(wd, frames, k1, "c3report.seek back to")
    check("the left arm drawn differs between the two frames (the arms moved)",
          a["left"] and b["left"] and spread(a["left"], b["left"]) > 0.01,
          (a["left"], b["left"]))
    check("after the scrub back, the trail holds no frame after the one shown",
          len(b["trail"]) <= k1 + 1 and len(b["trail"]) < len(a["trail"]),
          (len(b["trail"]), k1, len(a["trail"])))
    wd.js(SEEK_BY_INPUT, k3)
    check_shown(wd, frames, k3, "#timeline input to")
    shot = os.path.join(WORK, "report-page.png")
    wd.js(SEEK_BY_INPUT, k2)
    png = wd.screenshot(shot)
    check("a screenshot of report.html (PNG)", png[:8] == b"\x89PNG\r\n\x1a\n", png[:16])
    info(f"screenshot: {shot}")
    try:
        full = os.path.join(WORK, "report-page-full.png")
        wd.full_screenshot(full)
        info(f"full-page screenshot: {full}")
    except (WebDriverError, KeyError) as e:
        info(f"no full-page screenshot: {e}")

    # Play from the first frame: the index runs on with the wall clock.
    wd.js("window.c3report.seek(0);")
    wd.click("#play")
    moved = wait_until(lambda: (wd.js("return window.c3report.index;") or 0) >= 5, 30, 0.1)
    check("#play: the frames play on (index past 5)", moved, wd.js("return window.c3report.index;"))
    wd.click("#play")
    check("... and #play again pauses", wd.js("return document.getElementById('play').textContent;")
          == "play")
    for line in js_errors(wd)[:10]:
        info("page console: " + line[:300])
    check("no script error in the page", not js_errors(wd), js_errors(wd)[:3])


def play_without_three(wd, rep, frames, err):
    """ui.three_js_file unreadable: c3-teleop warned; the page says so and still plays."""
    with open(err) as f:
        text = f.read()
    check("without three.js: c3-teleop warns on stderr",
          "warning: ui.three_js_file" in text and "no 3D view" in text, text[-400:])
    wd.go("file://" + os.path.join(rep, "report.html"))
    v = wait_until(lambda: (lambda v: v if not v["missing"] and v["error"] else None)(wd.js(VIEW)), 30,
                   0.2) or wd.js(VIEW)
    check("... the 3D view is not ready and says why (view.error)",
          not v["missing"] and v["ready"] is False and "three.js" in (v["error"] or ""), v)
    note = wd.js("return document.getElementById('view').textContent;")
    check("... the page says so (no 3D view, ui.three_js_file)",
          "no 3D view" in note and "ui.three_js_file" in note, note)
    k = len(frames) // 2
    wd.js(SEEK_BY_INPUT, k)
    s = wd.js("return {index: window.c3report.index, state: document.getElementById('state').textContent,"
              " samples: window.c3ui.charts.samples};")
    check("... and the timeline still plays the frames (index, state, charts)",
          s["index"] == k and s["state"] == frames[k]["state"] and s["samples"] > 0, s)


def main():
    t_start = time.monotonic()
    os.makedirs(WORK, exist_ok=True)
    chromium, driver = find_browser()
    if not chromium or not driver:
        check("chromium and chromedriver are installed", False,
              f"chromium: {chromium or 'missing'}, chromedriver: {driver or 'missing'}; "
              "run scripts/setup.sh (it installs the packages chromium and chromium-driver)")
        return 1
    # Both reports at once (two cores); each is a whole simulation.
    full = make_report("rep")
    bare = make_report("rep-no-three", '[ui]\nthree_js_file = "/nonexistent/three.min.js"\n')
    results = []
    for p, rep, err in (full, bare):
        try:
            rc = p.wait(timeout=500)
        except subprocess.TimeoutExpired:
            p.kill()
            rc = p.wait()
        results.append(rc)
        check(f"c3-teleop --report {os.path.basename(rep)}: exit 0", rc == 0,
              f"exit {rc}; {open(err).read()[-400:]}")
    info(f"reports made in {time.monotonic() - t_start:.1f} s")
    if not os.path.exists(os.path.join(full[1], "report.html")):
        check("report.html written", False, full[1])
        return 1
    size = os.path.getsize(os.path.join(full[1], "report.html"))
    data, html = page_data(full[1])
    info(f"report.html: {size} bytes, of which the data {len(json.dumps(data, separators=(',', ':')))}")
    check("report.html holds three.js inline (needs no server)", 'REVISION="' in html)
    frames = check_data(full[1], data)
    wd = None
    try:
        wd = WebDriver(driver, chromium, WORK)
        info(f"chromium {wd.browser} headless, args {' '.join(CHROME_ARGS)}")
        play_report(wd, full[1], frames)
        if results[1] == 0:
            play_without_three(wd, bare[1], page_data(bare[1])[0]["frames"], bare[2])
    except (WebDriverError, OSError, KeyError, TypeError, ValueError, StopIteration) as e:
        check("the browser session", False, f"{type(e).__name__}: {e}")
    finally:
        if wd:
            wd.quit()
    info(f"total {time.monotonic() - t_start:.1f} s")
    return 1 if FAILED else 0


if __name__ == "__main__":
    sys.exit(main())
