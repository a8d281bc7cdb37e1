// The dashboard page: one self-contained HTML document (inline CSS and JS, no external URLs).
#include "pvm/serve.h"

namespace pvm {

const std::string& dashboard_html() {
  static const std::string page = R"HTML(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>pvm dashboard</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body{background:#1e1f22;color:#ddd;font:13px/1.4 system-ui,sans-serif;margin:0;padding:10px}
h1{font-size:16px;margin:0 0 8px} .row{display:flex;gap:12px;flex-wrap:wrap;align-items:flex-start}
.box{background:#2a2c30;border-radius:6px;padding:8px} #panels{max-width:100%;image-rendering:pixelated;display:block}
button{background:#3d4250;color:#eee;border:1px solid #555;border-radius:4px;padding:3px 8px;margin:2px;cursor:pointer}
button:hover{background:#505770} input,select{background:#15161a;color:#eee;border:1px solid #555;border-radius:3px;padding:2px 4px}
table{border-collapse:collapse} td{padding:1px 8px 1px 0} .k{color:#9ab} #log{height:130px;overflow:auto;font:12px monospace;white-space:pre-wrap}
.err{color:#f88} .ok{color:#8f8} canvas{background:#15161a;border-radius:4px}
</style></head><body>
<h1>pvm — <span id="model">…</span> <span id="state" style="color:#fc6"></span></h1>
<div class="row">
 <div class="box"><img id="panels" alt="panels: input, hidden state, predictions, |error|, heatmaps, tracking"></div>
 <div class="box" style="min-width:330px">
  <table>
   <tr><td class="k">step</td><td id="step">–</td></tr>
   <tr><td class="k">steps/s</td><td id="rate">–</td></tr>
   <tr><td class="k">run</td><td id="range">–</td></tr>
   <tr><td class="k">learning</td><td id="lr">–</td></tr>
   <tr><td class="k">readout lr</td><td id="rlr">–</td></tr>
   <tr><td class="k">context</td><td id="ctx">–</td></tr>
   <tr><td class="k">input</td><td id="mode">–</td></tr>
   <tr><td class="k">error</td><td id="errs">–</td></tr>
  </table>
  <div style="margin-top:6px">
   <button id="pause">pause</button><button id="resume">resume</button>
   <button id="step1">step</button> <input id="stepn" size="5" value="10"><button id="stepN">step N</button>
   <button id="finish">finish</button><button id="snapshot">snapshot</button><br>
   <button data-cmd="freeze_learning">freeze learning</button><button data-cmd="unfreeze_learning">unfreeze</button>
   <button data-cmd="nanscheck">nanscheck</button><br>
   <button data-cmd="enable lateral">lateral on</button><button data-cmd="disable lateral">lateral off</button>
   <button data-cmd="enable feedback">feedback on</button><button data-cmd="disable feedback">feedback off</button><br>
   set lr layer <input id="lrl" size="3" value="all"> = <input id="lrv" size="8" value="0.0001"><button id="setlr">set</button>
   readout <input id="rlrv" size="8" value="0.001"><button id="setrlr">set</button><br>
   input <select id="modesel"></select><button id="modeon">on</button><button id="modeoff">off</button><br>
   <input id="cmd" size="34" placeholder="any command, e.g. get unit 0 hidden"><button id="send">send</button>
  </div>
  <div id="log" class="box" style="margin-top:6px"></div>
 </div>
</div>
<div class="row" style="margin-top:10px">
 <div class="box"><div>per-layer mean |prediction error|</div><canvas id="errc" width="520" height="200"></canvas></div>
 <div class="box"><div>learning rates (log scale)</div><canvas id="lrc" width="520" height="200"></canvas></div>
</div>
<script>
"use strict";
const token = new URLSearchParams(location.search).get("token") || "";
const hdr = token ? {"X-PVM-Token": token} : {};
const $ = id => document.getElementById(id);
const colors = ["#4fc3f7","#ffb74d","#81c784","#e57373","#ba68c8","#fff176","#90a4ae","#f06292"];
const modes = ["dream","blindspot","gray","noise","noise_spot","inverse_spot","partial_dream","blinks",
               "noisy_signal","inverse_spot_noise","dream_spot","deep_dream"];
for (const m of modes) { const o = document.createElement("option"); o.textContent = m; $("modesel").appendChild(o); }
function log(text, ok) {
  const d = document.createElement("div"); d.className = ok ? "ok" : "err"; d.textContent = text;
  $("log").prepend(d);
  while ($("log").childNodes.length > 60) $("log").lastChild.remove();
}
async function command(line) {
  try {
    const r = await fetch("api/command", {method: "POST", headers: hdr, body: line});
    const j = await r.json();
    log("> " + line + "\n" + (j.ok ? "ok " : "error: ") + j.reply, j.ok);
    refreshStatus();
    return j;
  } catch (e) { log("> " + line + "\n" + e, false); }
}
$("pause").onclick = () => command("pause");
$("resume").onclick = () => command("resume");
$("step1").onclick = () => command("step 1");
$("stepN").onclick = () => command("step " + $("stepn").value);
$("finish").onclick = () => command("finish");
$("snapshot").onclick = () => command("snapshot");
$("setlr").onclick = () => command("set lr " + $("lrl").value + " " + $("lrv").value);
$("setrlr").onclick = () => command("set readout_lr " + $("rlrv").value);
$("modeon").onclick = () => command($("modesel").value + " on");
$("modeoff").onclick = () => command($("modesel").value + " off");
$("send").onclick = () => { if ($("cmd").value.trim()) command($("cmd").value); };
$("cmd").addEventListener("keydown", e => { if (e.key === "Enter") $("send").onclick(); });
for (const b of document.querySelectorAll("button[data-cmd]")) b.onclick = () => command(b.dataset.cmd);
const fmt = v => (v === undefined || v === null) ? "–" : (Math.abs(v) >= 0.01 || v === 0 ? v.toFixed(4) : v.toExponential(2));
function chart(id, series, log10) {
  const c = $(id), g = c.getContext("2d"), W = c.width, H = c.height, L = 46, B = 18;
  g.clearRect(0, 0, W, H);
  let xs = [], lo = Infinity, hi = -Infinity;
  for (const s of series) for (const [x, y] of s) {
    if (log10 && !(y > 0)) continue;
    const v = log10 ? Math.log10(y) : y; xs.push(x); lo = Math.min(lo, v); hi = Math.max(hi, v);
  }
  g.fillStyle = "#888"; g.font = "11px sans-serif";
  if (!xs.length) { g.fillText("no data yet", L, H / 2); return; }
  if (!log10) lo = Math.min(lo, 0);
  if (hi - lo < 1e-12) hi = lo + 1;
  const x0 = Math.min(...xs), x1 = Math.max(x0 + 1, Math.max(...xs));
  const px = x => L + (x - x0) / (x1 - x0) * (W - L - 8), py = v => H - B - (v - lo) / (hi - lo) * (H - B - 8);
  g.strokeStyle = "#444"; g.beginPath(); g.moveTo(L, 4); g.lineTo(L, H - B); g.lineTo(W - 4, H - B); g.stroke();
  g.fillText(log10 ? "1e" + hi.toFixed(1) : hi.toPrecision(3), 2, 12);
  g.fillText(log10 ? "1e" + lo.toFixed(1) : lo.toPrecision(3), 2, H - B);
  g.fillText(String(x0), L, H - 4); g.fillText(String(x1), W - 60, H - 4);
  series.forEach((s, i) => {
    g.strokeStyle = colors[i % colors.length]; g.beginPath(); let first = true;
    for (const [x, y] of s) {
      if (log10 && !(y > 0)) { first = true; continue; }
      const X = px(x), Y = py(log10 ? Math.log10(y) : y);
      if (first) g.moveTo(X, Y); else g.lineTo(X, Y); first = false;
    }
    g.stroke(); g.fillStyle = colors[i % colors.length]; g.fillText("L" + i, W - 40, 14 + 12 * i);
  });
}
async function refreshStatus() {
  try {
    const r = await fetch("api/status", {headers: hdr});
    if (!r.ok) { $("state").textContent = r.status === 403 ? "forbidden: wrong or missing token" : "HTTP " + r.status; return; }
    const s = await r.json();
    $("model").textContent = (s.model || "") + " · " + (s.units || "?") + " units · " + (s.layers || "?") + " layers";
    $("step").textContent = s.step;
    $("rate").textContent = s.steps_per_s !== undefined ? s.steps_per_s.toFixed(1) : "–";
    $("range").textContent = (s.first_step ?? "?") + " → " + (s.last_step ?? "?");
    $("state").textContent = s.ended ? "ended" : s.paused ? (s.stepping > 0 ? "stepping" : "paused") : "running";
    const L = s.learning || {};
    $("lr").textContent = (L.effective_lr || []).map(fmt).join("  ") + (L.frozen ? "  (frozen)" : "");
    $("rlr").textContent = fmt(L.effective_readout_lr);
    $("ctx").textContent = "lateral " + L.lateral_factor + " · feedback " + L.feedback_factor;
    $("mode").textContent = s.input_mode;
    $("errs").textContent = (s.prediction_error || []).map(fmt).join("  ");
    const h = s.history || [], nl = s.layers || 0, es = [], ls = [];
    for (let l = 0; l < nl; ++l) { es.push(h.map(p => [p.step, p.err[l]])); ls.push(h.map(p => [p.step, p.lr[l]])); }
    chart("errc", es, false); chart("lrc", ls, true);
  } catch (e) { $("state").textContent = "disconnected"; }
}
let imgBusy = false;
function refreshPanels() {
  if (imgBusy) return;
  imgBusy = true;
  const img = new Image();
  img.onload = () => {
    const old = $("panels");
    img.id = "panels"; img.alt = old.alt; img.dataset.loads = String(+(old.dataset.loads || 0) + 1);
    old.replaceWith(img); imgBusy = false;
  };
  img.onerror = () => { imgBusy = false; };
  img.src = "api/panels.jpg?t=" + Date.now() + (token ? "&token=" + encodeURIComponent(token) : "");
}
setInterval(refreshStatus, 500);
setInterval(refreshPanels, 250);
refreshStatus(); refreshPanels();
</script></body></html>
)HTML";
  return page;
}

}  // namespace pvm
