"use strict";
// Zone maps and strip charts (plain 2D canvas; the contract is docs/operator.md, "The page's data").
// Every scene frame goes into fixed-size rings (memory never grows with run time); the
// canvases are redrawn at most once per animation frame, not once per message, so a busy
// page costs the browser the same whatever ui.rate_hz is.
(() => {
  const ARMS = ["left", "right"];
  const PLANES = { q1q2: [0, 1], q2q3: [1, 2] };  // the joints (u, v) of each zone plane
  const TRAIL_S = 10, STRIP_S = 20;               // how far back the trails and strips go
  const GAP_S = 0.5;  // frames further apart (or 3 frame periods at a slow ui.rate_hz) are
                      // not joined: a stall, a reconnect
  const ARM_COLOUR = { left: "#1565c0", right: "#e65100" };
  const JOINT_COLOUR = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2"];
  const FONT = "11px system-ui, sans-serif", BOLD = "bold 12px system-ui, sans-serif";
  // Strip columns, per arm after t: latency, position error, orientation error, |qd| x 6.
  const COL = { lat: 0, pos: 1, ori: 2, qd: 3 }, PER_ARM = 9;

  // A ring of rows of numbers (NaN: no value), allocated once; row 0 is the oldest.
  class Ring {
    constructor(rows, cols) { this.rows = rows; this.cols = cols; this.buf = new Float64Array(rows * cols); this.clear(); }
    clear() { this.start = 0; this.n = 0; }
    push(values) {
      const r = (this.start + this.n) % this.rows;
      if (this.n < this.rows) this.n++; else this.start = (this.start + 1) % this.rows;
      for (let c = 0; c < this.cols; c++) this.buf[r * this.cols + c] = values[c];
    }
    at(i, c) { return this.buf[((this.start + i) % this.rows) * this.cols + c]; }
    first(tMin) { let i = 0; while (i < this.n && this.at(i, 0) < tMin) i++; return i; }  // col 0 is t
  }

  const num = (x) => (typeof x === "number" && Number.isFinite(x) ? x : NaN);
  let model = null, last = null, tLast = -Infinity, rate = 0, gapS = GAP_S, pending = false;
  let trails = {}, strip = null;
  let zones = { left: { q1q2: [], q2q3: [] }, right: { q1q2: [], q2q3: [] } };

  // --- The canvases: created once, kept across models (tests hold references to them).
  function canvas(parent, cls) {
    const c = document.createElement("canvas");
    c.className = cls;
    parent.appendChild(c);
    return c;
  }
  function box(sectionId, cls) {
    const s = document.getElementById(sectionId), d = document.createElement("div");
    d.className = cls;
    (s || document.body).appendChild(d);
    return d;
  }
  const zoneDiv = box("zones", "c3-zonemaps"), stripDiv = box("charts", "c3-strips");
  const key = document.createElement("p");
  key.className = "c3-chart-key";
  key.textContent = "red: forbidden zone; dot: commanded; ring: measured; line: commanded over the last " +
    TRAIL_S + " s (fading with age)";
  zoneDiv.after(key);
  const zoneMaps = {};
  for (const arm of ARMS) {  // an arm's two planes side by side: the pair stays together
    const pair = document.createElement("div");
    pair.className = "c3-zonearm";
    zoneDiv.appendChild(pair);
    zoneMaps[arm] = {};
    for (const plane of Object.keys(PLANES)) zoneMaps[arm][plane] = canvas(pair, "c3-zonemap");
  }
  // Latency and the errors: both arms in one chart, one colour each; left drawn wider, under
  // right, so that equal values (the latency often is) still show both. Joint speeds: one
  // chart per arm, one colour per joint (twelve lines in one chart would not be legible).
  const armSeries = (col, digits) => ARMS.map((arm, a) => ({ label: arm, colour: ARM_COLOUR[arm], digits, width: 3 - 1.5 * a,
    at: (i) => strip.at(i, 1 + a * PER_ARM + col) }));
  const speedSeries = (arm) => [0, 1, 2, 3, 4, 5].map((j) => ({ label: "q" + (j + 1), colour: JOINT_COLOUR[j], digits: 2,
    at: (i) => strip.at(i, 1 + ARMS.indexOf(arm) * PER_ARM + COL.qd + j) / cap(arm, j) }));
  // floor: the y axis spans at least [0, floor], so that noise near zero does not fill it.
  const STRIPS = [
    { title: "latency (hand frame to setpoint)", unit: "ms", floor: 50, series: armSeries(COL.lat, 1) },
    { title: "position error", unit: "mm", floor: 5, series: armSeries(COL.pos, 1) },
    { title: "orientation error", unit: "deg", floor: 2, series: armSeries(COL.ori, 2) },
    { title: "left joint speed |qd_cmd| / cap", unit: "", yName: "x cap", floor: 1.2, capLine: true, series: speedSeries("left") },
    { title: "right joint speed |qd_cmd| / cap", unit: "", yName: "x cap", floor: 1.2, capLine: true, series: speedSeries("right") },
  ];
  for (const s of STRIPS) s.canvas = canvas(stripDiv, "c3-strip");
  function cap(arm, j) {
    const m = model && model.arms && model.arms[arm];
    const c = m && m.qd_cap_deg_s ? num(m.qd_cap_deg_s[j]) : NaN;
    return c > 0 ? c : NaN;  // no cap known: no fraction (a gap, not a made-up number)
  }

  // --- Data in.
  // The rings are sized from the model's rate: ~TRAIL_S / ~STRIP_S of frames, with some
  // slack in the strip for frames that come early; a new size starts them afresh.
  function size(hz) {
    if (hz === rate && strip) return;
    rate = hz;
    gapS = Math.max(GAP_S, 3 / hz);
    for (const arm of ARMS) trails[arm] = new Ring(Math.ceil(TRAIL_S * hz) + 1, 4);  // t, q1, q2, q3
    strip = new Ring(Math.ceil(STRIP_S * hz * 1.25) + 1, 1 + ARMS.length * PER_ARM);
  }
  function clearRings() { for (const arm of ARMS) trails[arm].clear(); strip.clear(); }
  size(30);

  // A model (again on each reconnect): the maps' ranges and zones come from it.
  function takeModel(m) {
    model = m;
    const hz = num(m && m.rate_hz);
    size(hz >= 1 ? Math.min(hz, 120) : 30);
    for (const arm of ARMS) {
      for (const plane of Object.keys(PLANES)) zones[arm][plane] = [];
      const zs = (m && m.arms && m.arms[arm] && m.arms[arm].zones) || [];
      for (const z of zs) {
        const v = (z.vertices_deg || []).filter((p) => Number.isFinite(p[0]) && Number.isFinite(p[1]));
        if (zones[arm][z.plane] && v.length >= 3) zones[arm][z.plane].push(v);
      }
    }
    schedule();
  }

  const row = new Float64Array(1 + ARMS.length * PER_ARM);
  function takeScene(s) {
    if (!s || !s.arms || !Number.isFinite(s.t_s)) return;
    // Controller time ran backwards: a new c3-teleop run behind the same page; its past
    // is not ours to join onto.
    if (s.t_s < tLast) clearRings();
    tLast = s.t_s;
    last = s;
    row[0] = s.t_s;
    ARMS.forEach((arm, a) => {
      const x = s.arms[arm] || {}, q = x.q_cmd_deg || [], qd = x.qd_cmd_deg_s || [];
      const o = 1 + a * PER_ARM;
      row[o + COL.lat] = num(x.latency_ms);
      row[o + COL.pos] = num(x.pos_error_mm);
      row[o + COL.ori] = num(x.ori_error_deg);
      for (let j = 0; j < 6; j++) row[o + COL.qd + j] = Math.abs(num(qd[j]));
      if (x.q_cmd_deg) trails[arm].push([s.t_s, num(q[0]), num(q[1]), num(q[2])]);
    });
    strip.push(row);
    api.samples++;
    schedule();
  }

  // --- Drawing.
  function schedule() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; draw(); });
  }
  // The canvas's backing store at the device's pixel density, drawn in CSS pixels.
  function fit(c) {
    const dpr = window.devicePixelRatio || 1, w = c.clientWidth, h = c.clientHeight;
    if (w < 20 || h < 20) return null;  // hidden or collapsed: nothing to draw into
    const W = Math.round(w * dpr), H = Math.round(h * dpr);
    if (c.width !== W || c.height !== H) { c.width = W; c.height = H; }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    g.font = FONT;
    return { g, w, h };
  }
  // Round tick values (1, 2, 5 x 10^k) about px apart, at least three of them.
  function ticks(lo, hi, span, px) {
    const raw = (hi - lo) / Math.max(3, Math.floor(span / px));
    if (!(raw > 0)) return [];
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const near = (s) => Math.abs(Math.log(s / raw));
    const step = [1, 2, 5, 10].map((k) => k * p).reduce((a, b) => (near(b) < near(a) ? b : a));
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-6; v += step) out.push(Math.abs(v) < step * 1e-6 ? 0 : v);
    return out;
  }
  // The smallest round number (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k) at or above x > 0.
  function niceCeil(x) {
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    return [1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10].map((k) => k * p).find((v) => v >= x);
  }
  const label = (v) => String(+v.toFixed(6));
  // The frame, grid and tick labels of a plot area b = {x0, y0, x1, y1} mapping [xr] x [yr].
  function axes(g, b, xr, yr, xName, yName) {
    const X = (u) => b.x0 + ((u - xr[0]) / (xr[1] - xr[0])) * (b.x1 - b.x0);
    const Y = (v) => b.y1 - ((v - yr[0]) / (yr[1] - yr[0])) * (b.y1 - b.y0);
    g.strokeStyle = "#e4e6ea"; g.fillStyle = "#555"; g.lineWidth = 1;
    g.textAlign = "center"; g.textBaseline = "top";
    for (const u of ticks(xr[0], xr[1], b.x1 - b.x0, 60)) {
      g.beginPath(); g.moveTo(X(u), b.y0); g.lineTo(X(u), b.y1); g.stroke();
      g.fillText(label(u), X(u), b.y1 + 3);
    }
    g.textAlign = "right"; g.textBaseline = "middle";
    for (const v of ticks(yr[0], yr[1], b.y1 - b.y0, 40)) {
      g.beginPath(); g.moveTo(b.x0, Y(v)); g.lineTo(b.x1, Y(v)); g.stroke();
      g.fillText(label(v), b.x0 - 4, Y(v));
    }
    g.strokeStyle = "#888"; g.strokeRect(b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0);
    g.textAlign = "center"; g.textBaseline = "top";
    g.fillText(xName, (b.x0 + b.x1) / 2, b.y1 + 16);
    g.save(); g.translate(10, (b.y0 + b.y1) / 2); g.rotate(-Math.PI / 2);
    g.textAlign = "center"; g.textBaseline = "middle"; g.fillText(yName, 0, 0); g.restore();
    return { X, Y };
  }
  const fmt = (v, d) => (Number.isFinite(v) ? v.toFixed(d) : "—");

  function drawZoneMap(c, arm, plane) {
    const f = fit(c);
    if (!f) return;
    const { g, w, h } = f, [ju, jv] = PLANES[plane], m = model && model.arms && model.arms[arm];
    g.font = BOLD; g.fillStyle = ARM_COLOUR[arm]; g.textAlign = "left"; g.textBaseline = "top";
    g.fillText(arm + " (q" + (ju + 1) + ", q" + (jv + 1) + ")", 4, 3);
    g.font = FONT;
    if (!m) { g.fillStyle = "#888"; g.fillText("waiting for the model", 4, 22); return; }
    const range = (j) => {
      const lo = num(m.q_min_deg && m.q_min_deg[j]), hi = num(m.q_max_deg && m.q_max_deg[j]);
      return hi > lo ? [lo, hi] : [-180, 180];
    };
    const b = { x0: 48, y0: 22, x1: w - 10, y1: h - 34 };
    const { X, Y } = axes(g, b, range(ju), range(jv), "q" + (ju + 1) + " [deg]", "q" + (jv + 1) + " [deg]");
    g.save();
    g.beginPath(); g.rect(b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0); g.clip();
    // The forbidden polygons; even-odd, as the supervisor tests a point against them.
    g.fillStyle = "rgba(211, 47, 47, 0.28)"; g.strokeStyle = "rgba(183, 28, 28, 0.8)";
    for (const v of zones[arm][plane]) {
      g.beginPath();
      v.forEach((p, k) => (k ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1]))));
      g.closePath(); g.fill("evenodd"); g.stroke();
    }
    // The commanded trail, fading with age: a few bands of equal alpha rather than a stroke
    // per segment.
    const pts = trailPoints(arm, plane), BANDS = 8;
    g.strokeStyle = ARM_COLOUR[arm]; g.lineWidth = 1.5; g.lineJoin = "round";
    for (let band = 0; band < BANDS; band++) {
      const i0 = Math.floor((band * pts.length) / BANDS), i1 = Math.floor(((band + 1) * pts.length) / BANDS);
      g.globalAlpha = 0.1 + (0.9 * (band + 1)) / BANDS;
      g.beginPath();
      for (let i = Math.max(1, i0); i < i1; i++) {
        const [a, p] = [pts[i - 1], pts[i]];
        if (!(p[2] - a[2] <= gapS) || !Number.isFinite(a[0] + a[1] + p[0] + p[1])) continue;
        g.moveTo(X(a[0]), Y(a[1])); g.lineTo(X(p[0]), Y(p[1]));
      }
      g.stroke();
    }
    g.globalAlpha = 1;
    // Now: measured as a hollow ring, commanded as a dot (white rim: visible on a zone).
    const s = last && last.arms && last.arms[arm];
    const at = (q) => (q ? [num(q[ju]), num(q[jv])] : [NaN, NaN]);
    const [ma, mb] = at(s && s.q_act_deg), [ca, cb] = at(s && s.q_cmd_deg);
    if (Number.isFinite(ma + mb)) {
      g.strokeStyle = "#222"; g.lineWidth = 2;
      g.beginPath(); g.arc(X(ma), Y(mb), 6, 0, 2 * Math.PI); g.stroke();
    }
    if (Number.isFinite(ca + cb)) {
      g.fillStyle = ARM_COLOUR[arm]; g.strokeStyle = "#fff"; g.lineWidth = 1.5;
      g.beginPath(); g.arc(X(ca), Y(cb), 4, 0, 2 * Math.PI); g.fill(); g.stroke();
    }
    g.restore();
    g.fillStyle = "#555"; g.textAlign = "right"; g.textBaseline = "top";
    g.fillText("cmd (" + fmt(ca, 1) + ", " + fmt(cb, 1) + ")", w - 10, 5);
  }

  // Trail points [u, v, t] of the last TRAIL_S of controller time, oldest first.
  function trailPoints(arm, plane) {
    const r = trails[arm], p = PLANES[plane], out = [];
    if (!r || !p) return out;
    for (let i = r.first(tLast - TRAIL_S); i < r.n; i++) out.push([r.at(i, 1 + p[0]), r.at(i, 1 + p[1]), r.at(i, 0)]);
    return out;
  }

  function drawStrip(s) {
    const f = fit(s.canvas);
    if (!f) return;
    const { g, w, h } = f;
    // The header: the quantity and unit, and each series' current value in its colour
    // (on a second line when the chart is too narrow for one).
    g.font = BOLD; g.fillStyle = "#222"; g.textAlign = "left"; g.textBaseline = "top";
    const title = s.title + (s.unit ? " [" + s.unit + "]" : "");
    g.fillText(title, 4, 3);
    const titleW = g.measureText(title).width;
    g.font = FONT;
    const i0 = strip.first(tLast - STRIP_S), n = strip.n;
    const now = s.series.map((x) => x.label + " " + (n ? fmt(x.at(n - 1), x.digits) : "—"));
    const widths = now.map((t) => g.measureText(t).width + 10), total = widths.reduce((a, b) => a + b, 0);
    const lines = titleW + 20 + total > w ? 2 : 1;
    let x = w - total;
    s.series.forEach((ser, k) => {
      g.fillStyle = ser.colour; g.textAlign = "left";
      g.fillText(now[k], x, lines === 1 ? 4 : 19); x += widths[k];
    });
    // Y from 0 to the larger of the floor and what is in view.
    let hi = s.floor;
    for (const ser of s.series) for (let i = i0; i < n; i++) { const v = ser.at(i); if (v > hi) hi = v; }
    if (hi > s.floor) hi = niceCeil(hi * 1.05);
    const t1 = Number.isFinite(tLast) ? tLast : 0, b = { x0: 48, y0: 6 + 16 * lines, x1: w - 10, y1: h - 30 };
    const { X, Y } = axes(g, b, [t1 - STRIP_S, t1], [0, hi], "t [s]", s.yName || s.unit);
    g.save();
    g.beginPath(); g.rect(b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0); g.clip();
    if (s.capLine) {
      g.strokeStyle = "#c62828"; g.setLineDash([6, 4]); g.lineWidth = 1.5;
      g.beginPath(); g.moveTo(b.x0, Y(1)); g.lineTo(b.x1, Y(1)); g.stroke(); g.setLineDash([]);
    }
    // A null (NaN) value or a pause longer than gapS breaks the line: a gap, not a guess.
    g.lineWidth = 1.5; g.lineJoin = "round";
    for (const ser of s.series) {
      g.strokeStyle = ser.colour; g.lineWidth = ser.width || 1.5; g.beginPath();
      let joined = false, tPrev = -Infinity;
      for (let i = i0; i < n; i++) {
        const t = strip.at(i, 0), v = ser.at(i);
        if (!Number.isFinite(v)) { joined = false; continue; }
        if (joined && t - tPrev <= gapS) g.lineTo(X(t), Y(v)); else g.moveTo(X(t), Y(v));
        joined = true; tPrev = t;
      }
      g.stroke();
    }
    if (s.capLine) {  // on top of the lines, with a white rim, so it stays readable
      g.font = BOLD; g.textAlign = "left"; g.textBaseline = "bottom"; g.lineWidth = 3;
      g.strokeStyle = "#fff"; g.strokeText("cap", b.x0 + 4, Y(1) - 1);
      g.fillStyle = "#c62828"; g.fillText("cap", b.x0 + 4, Y(1) - 1);
    }
    g.restore();
  }

  function draw() {
    for (const arm of ARMS) for (const plane of Object.keys(PLANES)) drawZoneMap(zoneMaps[arm][plane], arm, plane);
    for (const s of STRIPS) drawStrip(s);
  }

  // --- Wiring: redraw on new data, a resized section, or a new pixel density (zoom).
  const api = {
    zoneMaps,
    trail: (arm, plane) => trailPoints(arm, plane).map((p) => [p[0], p[1]]),
    samples: 0,
  };
  window.c3ui.charts = api;
  if (window.ResizeObserver) { const ro = new ResizeObserver(schedule); ro.observe(zoneDiv); ro.observe(stripDiv); }
  window.addEventListener("resize", schedule);
  window.c3ui.onModel(takeModel);
  window.c3ui.onScene(takeScene);
  schedule();
})();
