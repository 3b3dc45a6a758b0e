"use strict";
// report.html's stand-in for console.js (firmware/c3-teleop/report_html.hpp): the same
// window.c3ui that scene.js and charts.js register with, fed from the run's frames in the
// file (<script type="application/json" id="c3-report">) instead of a WebSocket, with a
// timeline to scrub and play. The frames: {scene: S, state: name, t_s: s} at ui.rate_hz.
window.c3ui = { model: null, scene: null, frames: 0, modelFns: [], sceneFns: [],
  onModel(fn) { this.modelFns.push(fn); if (this.model) fn(this.model); },
  onScene(fn) { this.sceneFns.push(fn); } };
(() => {
  // On a jump, the frames of this much time before the frame shown are fed too: the strip
  // charts (charts.js, 20 s) then show the window that ends at it, as they would have live.
  const HISTORY_S = 20;
  const $ = (id) => document.getElementById(id);
  let frames = [], index = -1, playing = null, raf = 0;
  window.c3report = { frames: 0, index: -1, error: null, seek: (k) => seek(k) };

  function feed(k) {
    const f = frames[k];
    c3ui.scene = f.scene;
    c3ui.frames++;
    for (const fn of c3ui.sceneFns) fn(f.scene, f);
  }

  // Frame k on the page. Forward by a little (playing, stepping): the frames in between, in
  // order. Anywhere else: from HISTORY_S before k. Going back in time, charts.js clears its
  // rings (controller time ran backwards: a new run), so nothing of the later frames stays;
  // going forward past HISTORY_S, what is left is older than any window it draws.
  function seek(k) {
    if (!frames.length) return;
    k = Math.max(0, Math.min(frames.length - 1, Math.round(Number(k)) || 0));
    if (k === index) return;
    let j = k;
    if (index >= 0 && k > index && frames[k].t_s - frames[index].t_s <= HISTORY_S) {
      j = index + 1;
    } else {
      while (j > 0 && frames[k].t_s - frames[j - 1].t_s <= HISTORY_S) j--;
    }
    for (let i = j; i <= k; i++) feed(i);
    index = window.c3report.index = k;
    show();
  }

  function show() {
    const f = frames[index], end = frames[frames.length - 1].t_s;
    const st = $("state");
    st.textContent = f.state;
    st.className = f.state;
    $("t").textContent = "t " + f.t_s.toFixed(3) + " s / " + end.toFixed(3) + " s, frame " +
      (index + 1) + " of " + frames.length;
    const tl = $("timeline");
    if (Number(tl.value) !== index) tl.value = String(index);
  }

  // Playing: simulated time runs with the wall clock (times the speed chosen); every frame
  // on the way is fed, so the charts see them all.
  function play() {
    if (index >= frames.length - 1) seek(0);
    cancelAnimationFrame(raf);  // one loop, anchored here (a new speed re-anchors it)
    playing = { wall0: performance.now(), t0: frames[index].t_s };
    $("play").textContent = "pause";
    raf = requestAnimationFrame(step);
  }
  function pause() {
    cancelAnimationFrame(raf);
    playing = null;
    $("play").textContent = "play";
  }
  function step(now) {
    if (!playing) return;
    const speed = Number($("speed").value) || 1;
    const t = playing.t0 + ((now - playing.wall0) / 1000) * speed;
    let k = index;
    while (k + 1 < frames.length && frames[k + 1].t_s <= t) k++;
    seek(k);
    if (index >= frames.length - 1) { pause(); return; }
    raf = requestAnimationFrame(step);
  }

  function start() {
    let data;
    try {
      data = JSON.parse($("c3-report").textContent);
    } catch (e) {
      window.c3report.error = "the report's data does not parse: " + e.message;
      $("t").textContent = window.c3report.error;
      return;
    }
    frames = Array.isArray(data.frames) ? data.frames : [];
    window.c3report.frames = frames.length;
    c3ui.model = data.model;
    for (const fn of c3ui.modelFns) fn(data.model);
    const tl = $("timeline");
    tl.max = String(Math.max(0, frames.length - 1));
    if (!frames.length) {
      $("t").textContent = "no frames: the run left no telemetry";
      tl.disabled = $("play").disabled = true;
      return;
    }
    tl.addEventListener("input", () => { pause(); seek(tl.value); });
    $("play").addEventListener("click", () => (playing ? pause() : play()));
    $("speed").addEventListener("change", () => { if (playing) play(); });  // from here, at the new speed
    seek(0);
  }
  // scene.js and charts.js come after this file: they have registered by then.
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
