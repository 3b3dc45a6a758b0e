// The operator page the UI server serves at "/" (ui_server.hpp): the controller's state,
// each arm's, the faults, the safety inputs and the grippers as the status stream gives
// them (ui.rate_hz), and the actions: servo on/off per arm, home, reset (with the token)
// and the e-stop (always shown, always enabled, no token). Self-contained: no script or
// style is fetched from anywhere.
#pragma once

#include <string_view>

namespace c3::teleop {

inline constexpr std::string_view kUiPage = R"html(<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>c3-teleop</title>
<style>
body { font: 14px/1.4 system-ui, sans-serif; margin: 0; background: #f4f5f7; color: #222; }
header { display: flex; align-items: center; gap: 16px; padding: 10px 16px; background: #1d2733; color: #fff; }
header h1 { font-size: 16px; margin: 0; font-weight: 600; }
#state { font-size: 18px; font-weight: 700; padding: 2px 10px; border-radius: 4px; background: #555; }
#state.Teleop { background: #2e7d32; } #state.Standby { background: #1565c0; }
#state.Stopping { background: #ef6c00; } #state.Fault { background: #c62828; }
#link { margin-left: auto; font-size: 12px; opacity: .8; }
#estop { position: fixed; right: 16px; bottom: 16px; width: 120px; height: 120px; border-radius: 60px;
         border: 6px solid #ffd600; background: #d50000; color: #fff; font-size: 20px; font-weight: 800; cursor: pointer; }
main { display: grid; grid-template-columns: repeat(auto-fit, minmax(300px, 1fr)); gap: 12px; padding: 12px 16px 150px; }
section { background: #fff; border-radius: 6px; padding: 10px 14px; box-shadow: 0 1px 2px rgba(0,0,0,.1); }
section h2 { font-size: 14px; margin: 0 0 6px; }
table { border-collapse: collapse; width: 100%; } td { padding: 2px 4px; border-bottom: 1px solid #eee; }
td:first-child { color: #666; width: 45%; }
button { margin: 2px; padding: 4px 10px; }
#log { font: 12px monospace; max-height: 220px; overflow: auto; white-space: pre-wrap; }
</style>
</head>
<body>
<header><h1>c3-teleop</h1><span id="state">?</span><span id="fault"></span><span id="link">connecting</span></header>
<main>
  <section id="arm-left"><h2>left arm</h2><table></table></section>
  <section id="arm-right"><h2>right arm</h2><table></table></section>
  <section id="cell"><h2>cell</h2><table></table></section>
  <section>
    <h2>actions</h2>
    <label>token <input id="token" type="password" size="34" autocomplete="off"></label><br>
    <button data-cmd="servo-on" data-arm="both">servo on</button>
    <button data-cmd="servo-on" data-arm="left">left on</button>
    <button data-cmd="servo-on" data-arm="right">right on</button><br>
    <button data-cmd="servo-off" data-arm="both">servo off</button>
    <button data-cmd="servo-off" data-arm="left">left off</button>
    <button data-cmd="servo-off" data-arm="right">right off</button><br>
    <button data-cmd="move-home" data-arm="both">home both</button>
    <button data-cmd="reset">reset</button>
    <div id="log"></div>
  </section>
</main>
<button id="estop" title="e-stop: always enabled, no token">E-STOP</button>
<script>
"use strict";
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
function show(s) {
  window.c3Status = s;
  const st = $("state"); st.textContent = s.state; st.className = s.state;
  $("fault").textContent = s.state === "Fault" ? "fault: " + s.last_fault : "";
  for (const arm of ["left", "right"]) {
    const a = s.arms[arm];
    const p = [["activity", a.activity], ["power", a.power], ["following", a.following],
               ["q_cmd [deg]", a.q_cmd_deg.map((x) => x.toFixed(1)).join(" ")],
               ["q_act [deg]", a.q_act_deg.map((x) => x.toFixed(1)).join(" ")],
               ["warnings", a.warnings.join(", ") || "none"]];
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
function connect() {
  ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.onopen = () => { $("link").textContent = "live"; };
  ws.onclose = () => { $("link").textContent = "disconnected: retrying"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.status) show(m.status);
    if (m.reply) { window.c3LastReply = m; log("#" + m.id + " " + JSON.stringify(m.reply)); }
  };
}
$("estop").onclick = () => send("estop");
for (const b of document.querySelectorAll("button[data-cmd]")) b.onclick = () => send(b.dataset.cmd, b.dataset.arm);
connect();
</script>
</body>
</html>
)html";

}  // namespace c3::teleop
