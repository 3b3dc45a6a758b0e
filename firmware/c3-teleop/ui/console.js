"use strict";
// The page's shared state: scene.js and charts.js register here for the model (once per
// connection) and the scene (every status frame); tests read it through WebDriver.
window.c3ui = { model: null, scene: null, frames: 0, modelFns: [], sceneFns: [],
  onModel(fn) { this.modelFns.push(fn); if (this.model) fn(this.model); },
  onScene(fn) { this.sceneFns.push(fn); } };
let ws = null, nextId = 1;
const $ = (id) => document.getElementById(id);
function log(line) { const l = $("log"); l.textContent = line + "\n" + l.textContent.slice(0, 4000); }
function rows(table, pairs) {
  table.replaceChildren(...pairs.map(([k, v]) => {
    const tr = document.createElement("tr");
    for (const x of [k, v]) { const td = document.createElement("td"); td.textContent = x; tr.appendChild(td); }
    return tr;
  }));
}
// What changed since the last status, as lines in #events: the state machine's
// transitions, each fault (by its tick), each arm's activity and interventions by kind.
let last = null;
const seenFaults = new Set();
function happenings(s) {
  const out = [];
  if (!last || last.state !== s.state) out.push("state " + (last ? last.state : "?") + " -> " + s.state);
  for (const f of s.faults) {
    const key = f.tick + ":" + f.reason;
    if (!seenFaults.has(key)) { seenFaults.add(key); out.push("fault " + f.reason + " (tick " + f.tick + ")"); }
  }
  for (const arm of ["left", "right"]) {
    const a = s.arms[arm], b = last && last.arms[arm];
    if (b && a.activity !== b.activity) out.push(arm + ": " + b.activity + " -> " + a.activity);
    for (const [kind, n] of Object.entries(a.interventions || {})) {
      const before = b && b.interventions ? b.interventions[kind] : n;
      if (n > before) out.push(arm + ": intervention " + kind + " +" + (n - before) + " (" + n + ")");
    }
  }
  last = s;
  return out;
}
function show(s) {
  window.c3Status = s;
  const now = new Date().toLocaleTimeString();
  const ev = $("events");
  for (const line of happenings(s)) {
    const d = document.createElement("div");
    d.textContent = now + "  " + line;
    ev.prepend(d);
    while (ev.childElementCount > 200) ev.lastChild.remove();
  }
  const st = $("state"); st.textContent = s.state; st.className = s.state;
  $("fault").textContent = s.state === "Fault" ? "fault: " + s.last_fault : "";
  for (const arm of ["left", "right"]) {
    const a = s.arms[arm];
    const p = [["activity", a.activity], ["power", a.power], ["following", a.following],
               ["q_cmd [deg]", a.q_cmd_deg.map((x) => x.toFixed(1)).join(" ")],
               ["q_act [deg]", a.q_act_deg.map((x) => x.toFixed(1)).join(" ")],
               ["warnings", a.warnings.join(", ") || "none"],
               ["interventions", Object.entries(a.interventions || {}).filter(([, n]) => n > 0)
                 .map(([k, n]) => k + " " + n).join(", ") || "none"]];
    if (a.gripper) p.push(["gripper", a.gripper.command + " (" + a.gripper.source + ")"]);
    rows($("arm-" + arm).querySelector("table"), p);
  }
  const c = [["bus", s.bus || ""], ["min arm distance [mm]", (s.min_arm_distance_m * 1000).toFixed(1)],
             ["slips", s.timing.slips], ["faults", s.faults.map((f) => f.reason).join(", ") || "none"]];
  if (s.io) c.push(["e-stop", s.io.estop], ["enabling switch", s.io.enabled], ["door closed", s.io.door_closed]);
  rows($("cell").querySelector("table"), c);
}
function send(cmd, arm) {
  if (!ws || ws.readyState !== 1) { log(cmd + ": not connected"); return; }
  const m = { id: nextId++, cmd: cmd };
  if (arm) m.arm = arm;
  if (cmd !== "estop") m.token = $("token").value;
  ws.send(JSON.stringify(m));
}
// The token in the handshake keeps this page a place that pages without it cannot take
// (ui_server.hpp): the one typed in, or the one in the address's fragment (#token=T: never
// sent to the server, dropped from the address bar once read).
const fromHash = new URLSearchParams(location.hash.slice(1)).get("token");
if (fromHash) { $("token").value = fromHash; history.replaceState(null, "", location.pathname + location.search); }
function connect() {
  const t = $("token").value;
  ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" +
                     (t ? "?token=" + encodeURIComponent(t) : ""));
  ws.onopen = () => { $("link").textContent = "live"; };
  ws.onclose = () => { $("link").textContent = "disconnected: retrying"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.model) { c3ui.model = m.model; for (const fn of c3ui.modelFns) fn(m.model); }
    if (m.status) { c3ui.frames++; show(m.status); }
    if (m.scene) { c3ui.scene = m.scene; for (const fn of c3ui.sceneFns) fn(m.scene, m.status); }
    if (m.reply) { window.c3LastReply = m; log("#" + m.id + " " + JSON.stringify(m.reply)); }
  };
}
$("estop").onclick = () => send("estop");
for (const b of document.querySelectorAll("button[data-cmd]")) b.onclick = () => send(b.dataset.cmd, b.dataset.arm);
connect();
