// The View module's page: draws the latest state from the WebSocket, sends operator commands.
// No file from outside the machine: this script, view.css and index.html ship with the host.
"use strict";

const TEAM_COLOUR = ["#3b7dff", "#f2d024"];
const TEAM_NAME = ["blue", "yellow"];
const field = document.getElementById("field");
let fctx = field.getContext("2d");
const budget = document.getElementById("budget");
const bctx = budget.getContext("2d");
const drawnEl = document.getElementById("drawn");
let latest = null;        // the newest state received (older ones are never drawn)
let pending = false;      // a redraw is scheduled
let ws = null;
let drawnCount = 0;
const history = [];       // host frame splits for the plot
let lastHostFrame = -1;
let lastPanels = -1e9;
let geometry = null, choices = null;    // when the panels and the plot were last drawn (ms)

function send(msg) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => {
    document.body.dataset.connected = "1";
    setStatus("connected", "ok");
  };
  ws.onclose = () => {
    document.body.dataset.connected = "0";
    setStatus("disconnected; retrying", "bad");
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.k === "ack") {
      document.getElementById("error").textContent = msg.ok ? "" : `refused: ${msg.error}`;
      return;
    }
    // the geometry and the skill choices come when they change (null: keep the last)
    if (msg.geometry) geometry = msg.geometry; else msg.geometry = geometry;
    if (msg.choices) choices = msg.choices; else msg.choices = choices;
    latest = msg;
    record(msg);
    if (!pending) {
      pending = true;
      requestAnimationFrame(draw);
    }
  };
}

function setStatus(text, cls) {
  const el = document.getElementById("status");
  el.textContent = text;
  el.className = cls;
}

// ------------------------------------------------------------------ field geometry

let view = { scale: 0.1, cx: 500, cy: 350 };

function layout(geo) {
  const L = geo.field_length + 2 * geo.boundary_width;
  const W = geo.field_width + 2 * geo.boundary_width;
  const s = Math.min(field.width / L, field.height / W);
  view = { scale: s, cx: field.width / 2, cy: field.height / 2 };
}
function px(xm) { return view.cx + xm * 1000 * view.scale; }
function py(ym) { return view.cy - ym * 1000 * view.scale; }
function fromPx(x, y) {
  return [(x - view.cx) / view.scale / 1000, -(y - view.cy) / view.scale / 1000];
}

// the field's lines drawn once per geometry into an offscreen canvas, then copied
let fieldCache = { key: null, canvas: null };
function drawField(geo) {
  const key = geo;  // a new geometry is a new object
  if (fieldCache.key !== key) {
    const off = document.createElement("canvas");
    off.width = field.width;
    off.height = field.height;
    const ctx = fctx;
    fctx = off.getContext("2d");
    drawLines(geo);
    fctx = ctx;
    fieldCache = { key, canvas: off };
  }
  fctx.drawImage(fieldCache.canvas, 0, 0);
}

function drawLines(geo) {
  fctx.fillStyle = "#0b3d1a";
  fctx.fillRect(0, 0, field.width, field.height);
  fctx.strokeStyle = "#eee";
  fctx.lineWidth = 1.5;
  const hl = geo.field_length / 2000, hw = geo.field_width / 2000;
  if (geo.lines.length === 0) {
    fctx.strokeRect(px(-hl), py(hw), px(hl) - px(-hl), py(-hw) - py(hw));
    fctx.beginPath(); fctx.moveTo(px(0), py(hw)); fctx.lineTo(px(0), py(-hw)); fctx.stroke();
    fctx.beginPath();
    fctx.arc(px(0), py(0), geo.center_circle_radius * view.scale, 0, 2 * Math.PI);
    fctx.stroke();
  }
  for (const [, x1, y1, x2, y2] of geo.lines) {
    fctx.beginPath();
    fctx.moveTo(px(x1 / 1000), py(y1 / 1000));
    fctx.lineTo(px(x2 / 1000), py(y2 / 1000));
    fctx.stroke();
  }
  for (const [, cx, cy, r, a1, a2] of geo.arcs) {
    fctx.beginPath();
    // canvas angles run clockwise on screen (y down): negate SSL's
    fctx.arc(px(cx / 1000), py(cy / 1000), r * view.scale, -a2, -a1);
    fctx.stroke();
  }
  const gw = geo.goal_width / 2000, gd = geo.goal_depth / 1000;
  fctx.lineWidth = 3;
  for (const side of [-1, 1]) {
    fctx.strokeStyle = side < 0 ? "#ccc" : "#ccc";
    fctx.beginPath();
    fctx.moveTo(px(side * hl), py(gw));
    fctx.lineTo(px(side * (hl + gd)), py(gw));
    fctx.lineTo(px(side * (hl + gd)), py(-gw));
    fctx.lineTo(px(side * hl), py(-gw));
    fctx.stroke();
  }
}

function arrow(x, y, vx, vy, colour) {
  const k = 0.5; // metres drawn per m/s
  const x2 = x + vx * k, y2 = y + vy * k;
  if (Math.hypot(vx, vy) < 0.05) return;
  fctx.strokeStyle = colour;
  fctx.lineWidth = 1.5;
  fctx.beginPath(); fctx.moveTo(px(x), py(y)); fctx.lineTo(px(x2), py(y2)); fctx.stroke();
  const a = Math.atan2(-(y2 - y), x2 - x);
  fctx.beginPath();
  fctx.moveTo(px(x2), py(y2));
  fctx.lineTo(px(x2) - 7 * Math.cos(a - 0.4), py(y2) - 7 * Math.sin(a - 0.4));
  fctx.lineTo(px(x2) - 7 * Math.cos(a + 0.4), py(y2) - 7 * Math.sin(a + 0.4));
  fctx.closePath();
  fctx.fillStyle = colour;
  fctx.fill();
}

function drawRobot(r, radius, filled, label) {
  const [team, id, x, y, yaw] = r;
  const R = radius * 1000 * view.scale;
  fctx.beginPath();
  fctx.arc(px(x), py(y), R, 0, 2 * Math.PI);
  if (filled) {
    fctx.fillStyle = TEAM_COLOUR[team];
    fctx.globalAlpha = r[8] === false ? 0.4 : 1.0;
    fctx.fill();
    fctx.globalAlpha = 1.0;
    fctx.strokeStyle = "#111";
    fctx.lineWidth = 1;
    fctx.stroke();
    fctx.beginPath();
    fctx.moveTo(px(x), py(y));
    fctx.lineTo(px(x) + R * Math.cos(yaw), py(y) - R * Math.sin(yaw));
    fctx.strokeStyle = "#111";
    fctx.lineWidth = 2;
    fctx.stroke();
    fctx.fillStyle = "#000";
    fctx.font = "bold 11px sans-serif";
    fctx.textAlign = "center";
    fctx.fillText(String(id), px(x), py(y) + 4);
    if (label) {
      fctx.fillStyle = "#fff";
      fctx.font = "10px sans-serif";
      fctx.fillText(label, px(x), py(y) - R - 4);
    }
  } else {
    fctx.beginPath();
    fctx.arc(px(x), py(y), R + 3, 0, 2 * Math.PI);
    fctx.setLineDash([3, 3]);
    fctx.strokeStyle = "#fff";
    fctx.lineWidth = 1.2;
    fctx.stroke();
    fctx.setLineDash([]);
  }
}

// ------------------------------------------------------------------ panels

function fmt(v, d = 2) { return (v === null || v === undefined) ? "–" : Number(v).toFixed(d); }

// the skill a role plays now (the Soccer module's: the kicker plays its strategy's skill,
// the others move to their role's place along the planned paths)
function skillOf(host, role) {
  if (role === "–") return host.strategy === "halt" ? "halt" : "–";
  if (role === "kicker") {
    if (host.strategy === "free_kick_ours") return host.skills.free_kick;
    if (host.strategy === "kickoff_ours") return "kick-off (pass after NORMAL_START)";
    if (host.strategy === "ball_placement_ours") return "place the ball";
    return host.skills.attack;
  }
  if (role === "receiver") return "receive";
  return "go to place";
}

function panels(st) {
  const host = st.host;
  const ref = host && host.ref;
  document.getElementById("referee").textContent = host
    ? (ref ? `${ref[0]} (stage ${ref[1]}, #${ref[2]}, score ${ref[3]}:${ref[4]})` : "no referee message")
      + ` · strategy ${host.strategy || "–"}`
    : "no host";
  const skills = document.getElementById("skills");
  if (host && st.choices) {
    const key = JSON.stringify([host.skills, st.choices]);
    if (skills.dataset.key !== key) {
      skills.dataset.key = key;
      skills.innerHTML = "";
      for (const role of Object.keys(st.choices)) {
        const label = document.createElement("label");
        label.textContent = `${role} `;
        const sel = document.createElement("select");
        sel.id = `skill-${role}`;
        sel.disabled = !st.can.skill;
        for (const name of st.choices[role]) {
          const o = document.createElement("option");
          o.value = o.textContent = name;
          if (host.skills[role] === name) o.selected = true;
          sel.appendChild(o);
        }
        sel.onchange = () => send({ op: "skill", role, name: sel.value });
        label.appendChild(sel);
        skills.appendChild(label);
        skills.appendChild(document.createElement("br"));
      }
    }
  } else if (host) {
    skills.textContent = Object.entries(host.skills || {}).map(([k, v]) => `${k}: ${v}`).join(", ");
  }
  const tbody = document.querySelector("#robots tbody");
  const rows = [];
  if (host) {
    for (const c of host.commands) {
      const [id, speed, dir, spin, kick, mode, dribble] = c;
      const role = host.roles[String(id)] || "–";
      const skill = skillOf(host, role);
      const kickText = kick ? `${kick} (${mode & 2 ? "chip" : "straight"}${mode & 1 ? ", forced" : ""}${mode & 4 ? "" : ", unarmed"})` : "0";
      rows.push(`<tr><td>${host.team} ${id}</td><td>${role}</td><td>${skill}</td><td>${fmt(speed)}</td><td>${fmt(dir * 180 / Math.PI, 0)}</td><td>${fmt(spin)}</td><td>${kickText}</td><td>${dribble}</td></tr>`);
    }
  }
  tbody.innerHTML = rows.join("");
  const radio = [];
  if (host) radio.push(`host sent ${host.radio[0]}, refused ${host.radio[1]}, seq ${host.radio[2]}`);
  if (st.truth) {
    const r = st.truth.radio;
    radio.push(`simulator: carried ${r.sent}, lost ${r.lost}, corrected ${r.corrected}, rejected ${r.rejected}`);
  }
  document.getElementById("radio").textContent = radio.join(" · ") || "–";
  const c = st.counters;
  document.getElementById("counters").textContent =
    `host datagrams ${c.host_datagrams} (bad ${c.host_rejected}), truth ${c.truth_datagrams}, ` +
    `page frames sent ${c.ws_sent}, dropped ${c.ws_dropped}, commands ${c.commands} (refused ${c.commands_rejected})` +
    (st.truth ? ` · sim frame ${st.truth.frame}${st.truth.paused ? " (paused)" : ""}` : "");
  if (st.error) document.getElementById("error").textContent = st.error;
  const src = [];
  if (host) src.push("host"); if (st.vision) src.push("vision"); if (st.truth) src.push("truth");
  if (st.replay) src.push("log");
  document.getElementById("source").textContent = `sources: ${src.join(", ") || "none yet"}`;
  const rep = document.getElementById("replay");
  rep.hidden = !st.replay;
  if (st.replay) {
    const seek = document.getElementById("replay-seek");
    seek.max = st.replay.duration;
    if (document.activeElement !== seek) seek.value = st.replay.t;
    document.getElementById("replay-play").textContent = st.replay.playing ? "pause" : "play";
    document.getElementById("replay-time").textContent = `${fmt(st.replay.t, 1)} / ${fmt(st.replay.duration, 1)} s`;
  }
  // what this view can command (dragons view's --referee, --control, --sim-control)
  for (const id of ["halt", "stop", "force-start"]) document.getElementById(id).disabled = !st.can.referee;
  for (const id of ["sim-pause", "sim-run", "sim-step", "place"]) document.getElementById(id).disabled = !st.can.sim;
  // the place menu: the ball and every robot known
  const place = document.getElementById("place");
  const robots = (st.truth && st.truth.robots) || (host && host.robots) || [];
  const want = ["", "ball", ...robots.map((r) => `${TEAM_NAME[r[0]]} ${r[1]}`)];
  if (place.options.length !== want.length) {
    const keep = place.value;
    place.innerHTML = "";
    for (const v of want) {
      const o = document.createElement("option");
      o.value = v;
      o.textContent = v === "" ? "nothing" : v === "ball" ? "the ball" : `robot ${v}`;
      place.appendChild(o);
    }
    place.value = keep;
  }
}

// every host frame the page hears of goes into the plot's history (drawing may be slower)
function record(st) {
  const host = st.host;
  if (host && host.n !== lastHostFrame) {
    lastHostFrame = host.n;
    history.push(host.ms);
    if (history.length > 600) history.shift();
  }
}

function plot() {
  const totals = history.map((ms) => ms.reduce((a, b) => a + b, 0));
  // ms at the top of the plot: 4, or more when frames took longer (the 95th percentile,
  // at most 20)
  const sorted = [...totals].sort((a, b) => a - b);
  const p95 = sorted.length ? sorted[Math.floor(0.95 * (sorted.length - 1))] : 0;
  const top = Math.min(20, Math.max(4, 1.1 * p95));
  const W = budget.width, H = budget.height;
  bctx.fillStyle = "#111";
  bctx.fillRect(0, 0, W, H);
  const colours = ["#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#edc948"];
  const names = ["tracker", "soccer", "policy", "encode", "view"];
  const dx = W / 600;
  history.forEach((ms, i) => {
    let y = H;
    ms.forEach((v, j) => {
      const h = Math.min(y, (v / top) * H);
      bctx.fillStyle = colours[j];
      bctx.fillRect(i * dx, y - h, Math.max(1, dx), h);
      y -= h;
    });
  });
  bctx.strokeStyle = "#f55";
  bctx.setLineDash([6, 4]);
  bctx.beginPath(); bctx.moveTo(0, H - (2 / top) * H); bctx.lineTo(W, H - (2 / top) * H); bctx.stroke();
  bctx.setLineDash([]);
  bctx.font = "11px sans-serif";
  names.forEach((n, j) => { bctx.fillStyle = colours[j]; bctx.fillText(n, 8 + j * 70, 12); });
  bctx.fillStyle = "#f55";
  bctx.fillText(`2 ms budget (top ${top.toFixed(1)} ms)`, W - 160, H - (2 / top) * H - 4);
  const last = totals.slice(-60).sort((a, b) => a - b);
  if (last.length) {
    bctx.fillStyle = "#ddd";
    bctx.fillText(`median of the last ${last.length} frames: ${last[last.length >> 1].toFixed(2)} ms`, W - 300, 12);
  }
}

// ------------------------------------------------------------------ the frame

function draw() {
  pending = false;
  const st = latest;
  if (!st) return;
  const geo = st.geometry;
  if (!geo) return;
  layout(geo);
  drawField(geo);
  const radius = geo.robot_radius / 1000;
  const truth = st.truth;
  const est = st.host || st.vision;
  const drawn = { n: ++drawnCount, robots: [], truth: [], ball: null, strategy: null, referee: null,
                  replay: st.replay || null,
                  sim_frame: truth ? truth.frame : null, host_frame: st.host ? st.host.n : null,
                  truth_clock: truth ? truth.clock : null, host_t: st.host ? st.host.t : null };
  if (truth) {
    for (const r of truth.robots) {
      drawRobot(r, radius, false);
      drawn.truth.push([r[0], r[1], r[2], r[3], r[5], r[6]]);
    }
    drawn.truth_ball = [truth.ball[0], truth.ball[1]];
    fctx.beginPath();
    fctx.arc(px(truth.ball[0]), py(truth.ball[1]), 5, 0, 2 * Math.PI);
    fctx.strokeStyle = "#fff"; fctx.setLineDash([2, 2]); fctx.stroke(); fctx.setLineDash([]);
  }
  if (st.host) {
    for (const [id, pts] of Object.entries(st.host.paths)) {
      fctx.strokeStyle = "rgba(180,255,180,0.85)";
      fctx.lineWidth = 1.5;
      fctx.setLineDash([6, 4]);
      fctx.beginPath();
      pts.forEach(([x, y], i) => (i ? fctx.lineTo(px(x), py(y)) : fctx.moveTo(px(x), py(y))));
      fctx.stroke();
      fctx.setLineDash([]);
      const [gx, gy] = pts[pts.length - 1];
      fctx.strokeRect(px(gx) - 3, py(gy) - 3, 6, 6);
    }
    drawn.strategy = st.host.strategy;
    drawn.skills = st.host.skills;
    drawn.referee = st.host.ref ? st.host.ref[0] : null;
  }
  if (est) {
    const ours = st.host ? (st.host.team === "blue" ? 0 : 1) : -1;
    for (const r of est.robots) {
      const label = r[0] === ours ? (st.host.roles[String(r[1])] || "") : "";
      drawRobot(r, radius, true, label);
      arrow(r[2], r[3], r[5], r[6], "#fff");
      drawn.robots.push([r[0], r[1], r[2], r[3]]);
    }
    const b = est.ball;
    fctx.beginPath();
    fctx.arc(px(b[0]), py(b[1]), Math.max(4, geo.ball_radius * view.scale), 0, 2 * Math.PI);
    fctx.fillStyle = "#ff8c00";
    fctx.fill();
    arrow(b[0], b[1], b[3], b[4], "#ff8c00");
    drawn.ball = [b[0], b[1]];
  }
  // the panels and the plot at 10 Hz: the page must cost the machine little (the host may
  // share its cores); the field at the rate states come
  const now = performance.now();
  if (now - lastPanels > 100) {
    lastPanels = now;
    panels(st);
    plot();
  }
  drawnEl.textContent = JSON.stringify(drawn);
}

// ------------------------------------------------------------------ operator input

for (const b of document.querySelectorAll("button[data-command]")) {
  b.onclick = () => send({ op: "referee", command: b.dataset.command });
}
document.getElementById("sim-pause").onclick = () => send({ op: "sim", speed: 0 });
document.getElementById("sim-run").onclick = () => send({ op: "sim", speed: 1 });
document.getElementById("sim-step").onclick = () => send({ op: "sim", speed: -1 });
document.getElementById("replay-play").onclick = () =>
  send({ op: "replay", play: !(latest && latest.replay && latest.replay.playing) });
document.getElementById("replay-seek").onchange = (ev) => send({ op: "replay", seek: Number(ev.target.value) });
document.getElementById("replay-speed").onchange = (ev) => send({ op: "replay", speed: Number(ev.target.value) });
field.onclick = (ev) => {
  const what = document.getElementById("place").value;
  if (!what) return;
  const rect = field.getBoundingClientRect();
  const [x, y] = fromPx((ev.clientX - rect.left) * field.width / rect.width,
                        (ev.clientY - rect.top) * field.height / rect.height);
  if (what === "ball") send({ op: "place", ball: [x, y] });
  else {
    const [team, id] = what.split(" ");
    send({ op: "place", robot: [team, Number(id), x, y, 0] });
  }
};

connect();
