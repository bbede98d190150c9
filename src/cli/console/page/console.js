// The WMRA operator console's page: plain JS, no build step. It talks to the server over one
// WebSocket (see src/cli/console/protocol.rs): JSON text both ways, and binary camera frames
// from the server (4-byte big-endian header length, JSON header, JPEG).
"use strict";

const HEARTBEAT_MS = 100;
const JOG_REPEAT_MS = 100;
const PLOT_SPAN_S = 30;

// What the page knows, also read by the end-to-end tests.
const wmra = {
  id: null, holder: null, state: null, outcome: null, frames: 0, lastFrameT: null,
  frameW: 320, frameH: 240, lastEllipse: null, lastMatches: 0, ellipsesDrawn: 0,
  matchFramesDrawn: 0, messages: [],
};
window.wmra = wmra;

const $ = (id) => document.getElementById(id);
const video = $("video");
const vctx = video.getContext("2d");
const matches = $("matches");
const mctx = matches.getContext("2d");
let goalBitmap = null;
let socket = null;
let heartbeat = null;
let jogTimer = null;

function send(msg) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(msg));
}
wmra.send = send;

function note(text, cls) {
  wmra.messages.push(text);
  const li = document.createElement("li");
  li.textContent = text;
  if (cls) li.className = cls;
  const list = $("messages");
  list.prepend(li);
  while (list.children.length > 20) list.lastChild.remove();
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(proto + "//" + location.host + "/ws" + location.search);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => {
    send({ type: "take_control" });
    heartbeat = setInterval(() => send({ type: "heartbeat" }), HEARTBEAT_MS);
  };
  socket.onclose = () => {
    clearInterval(heartbeat);
    $("prompt").textContent = "Disconnected from the console: reload the page.";
    $("prompt").className = "prompt alert";
    $("role").textContent = "disconnected";
    $("role").className = "badge";
  };
  socket.onmessage = (ev) => {
    if (typeof ev.data === "string") onText(JSON.parse(ev.data));
    else onFrame(ev.data);
  };
}

function onText(m) {
  switch (m.type) {
    case "welcome":
      wmra.id = m.id;
      $("run").textContent = m.run + (m.speed ? " at " + m.speed + "x" : "");
      break;
    case "state": onState(m); break;
    case "refused": note("Refused: " + m.reason, "refused"); break;
    case "notice": note(m.text); break;
    case "outcome":
      wmra.outcome = m;
      $("outcome").hidden = false;
      $("outcome").className = m.success ? "success" : "failure";
      $("outcome-text").textContent = m.text;
      break;
    case "starting":
      wmra.outcome = null;
      $("outcome").hidden = true;
      $("prompt").textContent = "Starting a run...";
      plots.weights.clear();
      plots.twist.clear();
      break;
  }
}

// States come every control cycle (80 a second at speed 4): the page shows the latest one
// once per animation frame.
let statePending = false;
function onState(s) {
  wmra.state = s;
  wmra.holder = s.holder;
  if (s.weights) plots.weights.push(s.t_s, [s.weights.w_x, s.weights.w_phi, s.weights.w_arm]);
  if (s.twist) plots.twist.push(s.t_s, s.twist);
  if (!statePending) {
    statePending = true;
    requestAnimationFrame(() => { statePending = false; showState(wmra.state); });
  }
}

function showState(s) {
  if (wmra.outcome === null) $("outcome").hidden = true;
  const mine = s.holder !== null && s.holder === wmra.id;
  $("role").textContent = mine ? "in control" : (s.holder === null ? "nobody in control" : "watching");
  $("role").className = mine ? "badge control" : "badge";
  $("take").hidden = mine || s.holder !== null;
  $("clock").textContent = "t = " + s.t_s.toFixed(2) + " s" + (s.speed ? " (" + s.speed.toFixed(1) + "x)" : "");
  $("phase").textContent = s.phase + (s.halt ? " (" + s.halt + ")" : "");
  $("distance").textContent = s.distance_m === null ? "-" : s.distance_m.toFixed(2) + " m";
  $("gripper-ir").textContent = s.gripper_ir_m === null ? "out of range" : s.gripper_ir_m.toFixed(2) + " m";
  $("chair").textContent = s.chair_v_m_s.toFixed(2) + " m/s, " + s.chair_omega_rad_s.toFixed(2) + " rad/s";
  const prompt = $("prompt");
  if (s.prompt) {
    prompt.textContent = s.prompt;
    prompt.className = s.halt ? "prompt alert" : "prompt";
  } else {
    prompt.textContent = "Phase: " + s.phase.replace("_", " ");
    prompt.className = "prompt";
  }
  $("stop").className = s.stop ? "latched" : "";
  $("release").disabled = !(s.stop && mine);
  $("hold").textContent = s.hold ? "Held at rest: " + s.hold : "";
  $("matches-box").hidden = s.phase !== "grasp";
  drawIr(s.ir);
}

function drawIr(ir) {
  const box = $("ir");
  if (box.children.length !== ir.length) {
    box.innerHTML = "";
    for (const r of ir) {
      const row = document.createElement("div");
      row.className = "irbar";
      row.innerHTML = "<span></span><div class='bar'></div><span></span>";
      row.children[0].textContent = r.name;
      box.appendChild(row);
    }
  }
  ir.forEach((r, i) => {
    const row = box.children[i];
    row.children[1].style.width = Math.max(0, Math.min(1, r.volts / 3.2)) * 10 + "em";
    row.children[2].textContent = r.volts.toFixed(2) + " V" + (r.range_m === null ? "" : ", " + r.range_m.toFixed(2) + " m");
  });
}

function onFrame(buf) {
  const n = new DataView(buf).getUint32(0, false);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const blob = new Blob([new Uint8Array(buf, 4 + n)], { type: "image/jpeg" });
  createImageBitmap(blob).then((bmp) => {
    if (header.kind === "goal") { goalBitmap = bmp; return; }
    wmra.frames += 1;
    wmra.lastFrameT = header.t_s;
    wmra.frameW = header.width_px;
    wmra.frameH = header.height_px;
    if (video.width !== header.width_px) { video.width = header.width_px; video.height = header.height_px; }
    vctx.drawImage(bmp, 0, 0);
    wmra.lastEllipse = header.ellipse;
    if (header.ellipse) drawEllipse(vctx, header.ellipse);
    if (header.matches) drawMatches(bmp, header);
  });
}

function drawEllipse(ctx, e) {
  ctx.strokeStyle = "#f00";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.ellipse(e.center_px[0], e.center_px[1], Math.max(1, e.size_px[0] / 2), Math.max(1, e.size_px[1] / 2),
    e.angle_deg * Math.PI / 180, 0, 2 * Math.PI);
  ctx.stroke();
  ctx.fillStyle = "#f00";
  ctx.fillRect(e.center_px[0] - 2, e.center_px[1] - 2, 4, 4);
  wmra.ellipsesDrawn += 1;
}

function drawMatches(bmp, header) {
  const w = header.width_px, h = header.height_px;
  if (matches.width !== 2 * w) { matches.width = 2 * w; matches.height = h; }
  mctx.fillStyle = "#000";
  mctx.fillRect(0, 0, 2 * w, h);
  if (goalBitmap) mctx.drawImage(goalBitmap, 0, 0, w, h);
  mctx.drawImage(bmp, w, 0);
  const sx = goalBitmap ? w / goalBitmap.width : 1, sy = goalBitmap ? h / goalBitmap.height : 1;
  mctx.lineWidth = 1;
  for (const [g, f] of header.matches) {
    mctx.strokeStyle = "#0f0";
    mctx.beginPath();
    mctx.moveTo(g[0] * sx, g[1] * sy);
    mctx.lineTo(w + f[0], f[1]);
    mctx.stroke();
    vctx.strokeStyle = "#0f0";
    vctx.strokeRect(f[0] - 2, f[1] - 2, 4, 4);
  }
  wmra.lastMatches = header.matches.length;
  wmra.matchFramesDrawn += 1;
  $("match-count").textContent = header.matches.length;
}

// The goal click: the canvas shows the frame scaled; the click's frame pixel is sent.
video.addEventListener("click", (ev) => {
  const r = video.getBoundingClientRect();
  const u = (ev.clientX - r.left) / r.width * video.width;
  const v = (ev.clientY - r.top) / r.height * video.height;
  send({ type: "click", u_px: u, v_px: v });
  note("Clicked " + u.toFixed(1) + ", " + v.toFixed(1) + " px");
});

function stop() { send({ type: "stop" }); }
$("stop").addEventListener("pointerdown", (ev) => { ev.preventDefault(); stop(); });
$("stop").addEventListener("click", stop);
// Space stops wherever the focus is; its key-up must not also press a focused button (Release).
document.addEventListener("keydown", (ev) => {
  if (ev.code === "Space") { ev.preventDefault(); stop(); }
}, true);
document.addEventListener("keyup", (ev) => {
  if (ev.code === "Space") ev.preventDefault();
}, true);
$("release").addEventListener("click", () => send({ type: "release" }));
$("restart").addEventListener("click", () => send({ type: "restart" }));
$("take").addEventListener("click", () => send({ type: "take_control" }));

// The jog pad: held to move, repeated while held; any let-go ends it.
function jogMessage(spec) {
  const t = spec.tool || [0, 0, 0];
  return {
    type: "jog", tool_twist: [t[0], t[1], t[2], 0, 0, 0],
    chair_v_m_s: spec.chair_v_m_s || 0, chair_omega_rad_s: spec.chair_omega_rad_s || 0,
  };
}
function jogEnd() {
  if (jogTimer !== null) { clearInterval(jogTimer); jogTimer = null; send({ type: "jog_end" }); }
}
for (const b of document.querySelectorAll("#jog button")) {
  const msg = jogMessage(JSON.parse(b.dataset.jog));
  b.addEventListener("pointerdown", (ev) => {
    ev.preventDefault();
    jogEnd();
    send(msg);
    jogTimer = setInterval(() => send(msg), JOG_REPEAT_MS);
  });
  for (const e of ["pointerup", "pointerleave", "pointercancel"]) b.addEventListener(e, jogEnd);
}
window.addEventListener("blur", jogEnd);

// Small strip charts of the latest PLOT_SPAN_S simulated seconds.
function Plot(canvas, names, colours) {
  const ctx = canvas.getContext("2d");
  let rows = [];
  let pending = false;
  function draw() {
    pending = false;
    const w = canvas.width, h = canvas.height;
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    if (rows.length < 2) return;
    const t1 = rows[rows.length - 1][0], t0 = t1 - PLOT_SPAN_S;
    let lo = Infinity, hi = -Infinity;
    for (const [, v] of rows) for (const x of v) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const X = (t) => (t - t0) / PLOT_SPAN_S * (w - 4) + 2;
    const Y = (x) => h - 14 - (x - lo) / (hi - lo) * (h - 20);
    ctx.strokeStyle = "#ddd";
    ctx.beginPath(); ctx.moveTo(0, Y(0)); ctx.lineTo(w, Y(0)); ctx.stroke();
    names.forEach((name, k) => {
      ctx.strokeStyle = colours[k];
      ctx.beginPath();
      rows.forEach(([t, v], i) => (i ? ctx.lineTo(X(t), Y(v[k])) : ctx.moveTo(X(t), Y(v[k]))));
      ctx.stroke();
      ctx.fillStyle = colours[k];
      ctx.fillText(name, 4 + k * 48, h - 2);
    });
    ctx.fillStyle = "#555";
    ctx.fillText(hi.toFixed(2), w - 40, 10);
    ctx.fillText(lo.toFixed(2), w - 40, h - 16);
  }
  return {
    push(t, values) {
      if (rows.length && t < rows[rows.length - 1][0]) rows = [];
      rows.push([t, values]);
      while (rows.length && rows[0][0] < t - PLOT_SPAN_S) rows.shift();
      if (!pending) { pending = true; requestAnimationFrame(draw); }
    },
    clear() { rows = []; draw(); },
  };
}
const plots = {
  weights: Plot($("weights"), ["w_x", "w_phi", "w_arm"], ["#c00", "#080", "#00c"]),
  twist: Plot($("twist"), ["vx", "vy", "vz", "wx", "wy", "wz"], ["#c00", "#080", "#00c", "#c80", "#808", "#088"]),
};

connect();
