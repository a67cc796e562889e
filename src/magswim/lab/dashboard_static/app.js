// magswim lab dashboard: one page for a live run and for a replay of its record.
// Plain JavaScript, canvas drawing, no remote assets. The server's protocol is described in
// magswim/lab/dashboard.py.
"use strict";

const TOKEN = document.querySelector('meta[name="magswim-token"]').content;
const $ = (id) => document.getElementById(id);
const wallNow = () => (performance.timeOrigin + performance.now()) / 1000; // [s], like time.time()

const COLORS = { x: "#1f77b4", y: "#d62728", path: "#1f77b4", plan: "#ff7f0e", lag: "#6a3d9a",
                 link: "#111", head: "#2ca02c", joint: "#e6b800", grid: "#e4e7eb", axis: "#555" };
const LIVE_WINDOW_S = 15;

// ------------------------------------------------------------------ state
const store = {
  mode: null, run: null, info: {}, samples: [], events: [], states: [],
  snapshot: {}, frame: null, frameHeader: null, historyDone: false,
  cursor: null, // null: follow the newest sample; else an index into samples
};
const stats = {
  updates: 0, updateTimes: [], latRecv: [], latDraw: [], frames: 0, frameTimes: [],
  clicks: [], acks: [], pendingDraw: null, lastGap: false, drawMs: [],
};
window.magswim = { store, stats, control, summary };

function pushBounded(arr, v, n) { arr.push(v); if (arr.length > n) arr.splice(0, arr.length - n); }
function percentile(a, p) {
  if (!a.length) return NaN;
  const s = [...a].sort((x, y) => x - y);
  return s[Math.min(s.length - 1, Math.floor(p / 100 * s.length))];
}
function rateOver(times, span) {
  const now = wallNow();
  const n = times.filter((t) => now - t <= span).length;
  return n / span;
}
function summary() {
  const last = (a, n) => a.slice(-n);
  return {
    updates: stats.updates, rate_hz: rateOver(stats.updateTimes, 2.0),
    frame_hz: rateOver(stats.frameTimes, 2.0),
    lat_recv_ms: last(stats.latRecv, 400).map((x) => x * 1e3),
    lat_draw_ms: last(stats.latDraw, 400).map((x) => x * 1e3),
    samples: store.samples.length, clicks: stats.clicks, acks: stats.acks,
    draw_ms: last(stats.drawMs, 400),
  };
}

// ------------------------------------------------------------------ geometry
function linkPoints(pose, lengths) {
  // pose = (x, y, theta_1..theta_N) [m, rad]; returns joint points [mm]
  if (!pose || pose[0] === null) return null;
  const pts = [[pose[0] * 1e3, pose[1] * 1e3]];
  if (!lengths) return pts;
  for (let i = 0; i < lengths.length && 2 + i < pose.length; i++) {
    const [x, y] = pts[pts.length - 1];
    pts.push([x + lengths[i] * 1e3 * Math.cos(pose[2 + i]), y + lengths[i] * 1e3 * Math.sin(pose[2 + i])]);
  }
  return pts;
}
function centroid(pts, lengths) {
  if (!pts) return null;
  if (!lengths || pts.length < 2) return pts[0];
  let sx = 0, sy = 0, sl = 0;
  for (let i = 0; i + 1 < pts.length; i++) {
    const L = lengths[i];
    sx += L * (pts[i][0] + pts[i + 1][0]) / 2; sy += L * (pts[i][1] + pts[i + 1][1]) / 2; sl += L;
  }
  return [sx / sl, sy / sl];
}
function addSample(s) {
  s._pts = linkPoints(s.pose, store.info.lengths_m);
  s._c = centroid(s._pts, store.info.lengths_m);
  store.samples.push(s);
  if (store.samples.length > 500000) store.samples.splice(0, 100000);
}
function lowerBound(arr, t) {
  let lo = 0, hi = arr.length;
  while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m].t < t) lo = m + 1; else hi = m; }
  return lo;
}

// ------------------------------------------------------------------ connection
let ws = null;
let retry = 500;
function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  ws = new WebSocket(`${proto}://${location.host}/ws?token=${encodeURIComponent(TOKEN)}`);
  ws.binaryType = "arraybuffer";
  setConn("connecting", "conn-wait");
  ws.onopen = () => { retry = 500; setConn("connected", "conn-ok"); };
  ws.onclose = () => {
    setConn(store.mode === "replay" || isStopped() ? "server closed" : "disconnected, retrying",
            "conn-bad");
    ws = null; updateButtons();
    // a finished run's page keeps its data (and its slider); only a live run reconnects
    if (!(store.mode === "replay" && store.historyDone) && !isStopped()) {
      setTimeout(connect, retry); retry = Math.min(retry * 2, 5000);
    }
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") onMessage(JSON.parse(ev.data), wallNow());
    else onFrame(ev.data);
  };
}
function setConn(text, cls) { const c = $("conn"); c.textContent = text; c.className = "pill " + cls; }

function onMessage(msg, recv) {
  switch (msg.type) {
    case "hello":
      if (store.run !== null && msg.run !== store.run) resetRun();
      store.mode = msg.mode; store.run = msg.run; setInfo(msg.info || {});
      store.samples = []; store.events = []; store.states = []; store.historyDone = false;
      $("mode").textContent = msg.mode === "live" ? "LIVE" : "REPLAY";
      $("mode").className = "pill " + (msg.mode === "live" ? "mode-live" : "mode-replay");
      $("run").textContent = "run " + (msg.run || "—");
      break;
    case "update": onUpdate(msg, recv); break;
    case "history_end":
      store.historyDone = true;
      if (store.mode === "replay" && store.samples.length) setCursor(store.samples.length - 1);
      requestDraw(); break;
    case "ack": onAck(msg); break;
  }
}
function resetRun() { store.cursor = null; store.frame = null; store.frameHeader = null; }
function setInfo(info) {
  store.info = info || {};
  for (const s of store.samples) { s._pts = linkPoints(s.pose, store.info.lengths_m); s._c = centroid(s._pts, store.info.lengths_m); }
  const what = store.info.lengths_m ? "centroid" : "tracked end point";
  $("path-note").textContent = `measured ${what}; ${store.info.planned || ""}`;
}
function onUpdate(msg, recv) {
  if (msg.info) { if (msg.run !== store.run) { store.run = msg.run; $("run").textContent = "run " + (msg.run || "—"); } setInfo(msg.info); }
  let newest = null;
  for (const d of msg.docs) {
    if (d.type === "sample") { addSample(d); newest = d; }
    else if (d.type === "event") pushBounded(store.events, d, 2000);
    else if (d.type === "state") pushBounded(store.states, d, 500);
  }
  if (msg.snapshot) store.snapshot = msg.snapshot;
  if (msg.gap) stats.lastGap = true;
  if (!msg.history && newest) {
    stats.updates += 1;
    pushBounded(stats.updateTimes, recv, 400);
    const born = newest.wall !== undefined ? newest.wall : newest.srv;
    if (born !== undefined) {
      pushBounded(stats.latRecv, recv - born, 2000);
      stats.pendingDraw = { born, recv };
    }
  }
  requestDraw();
}
function onFrame(buf) {
  const n = new DataView(buf).getUint32(0);
  const hdr = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const blob = new Blob([new Uint8Array(buf, 4 + n)], { type: hdr.mime || "image/jpeg" });
  createImageBitmap(blob).then((bmp) => {
    if (store.frame && store.frame.close) store.frame.close();
    store.frame = bmp; store.frameHeader = hdr; stats.frames += 1;
    pushBounded(stats.frameTimes, wallNow(), 200); requestDraw();
  }).catch(() => {});
}

// ------------------------------------------------------------------ requests
function control(action) {
  const click = wallNow();
  stats.clicks.push({ action, click_wall: click });
  $("ack").textContent = `${action} sent…`;
  if (ws && ws.readyState === WebSocket.OPEN) {
    ws.send(JSON.stringify({ type: action, click_wall: click }));
  } else {
    fetch(`api/${action}?token=${encodeURIComponent(TOKEN)}`, { method: "POST" })
      .then((r) => r.json()).then(onAck)
      .catch((e) => { $("ack").textContent = `${action} failed: ${e}`; });
  }
}
function onAck(a) {
  a.ack_wall = wallNow();
  stats.acks.push(a);
  $("ack").textContent = `${a.action}: ${a.ok ? "accepted" : "refused"}${a.detail ? " (" + a.detail + ")" : ""}`;
  $("ack").className = "ack " + (a.ok ? "ack-ok" : "ack-bad");
}

// ------------------------------------------------------------------ what is shown
function isStopped() { return (store.snapshot.state || "") === "stopped"; }
function cursorIndex() {
  const n = store.samples.length;
  if (!n) return -1;
  return store.cursor === null ? n - 1 : Math.min(store.cursor, n - 1);
}
function setCursor(i) {
  const n = store.samples.length;
  store.cursor = (i === null || i >= n - 1) && store.mode === "live" && !isStopped() ? null : i;
  requestDraw();
}
function shownState() {
  // the run's own state, unless the slider points into the past
  const i = cursorIndex(), n = store.samples.length;
  const snap = store.snapshot;
  if (store.cursor !== null && i >= 0 && i < n - 1) {
    const s = store.samples[i];
    let reason = "";
    if (s.state === "paused") {
      for (let j = store.events.length - 1; j >= 0; j--) {
        const e = store.events[j];
        if (e.t !== null && e.t <= s.t + 1e-9 && ["pause", "suspend"].includes(e.kind)) {
          reason = e.kind === "suspend" ? "tracking lost" : (e.reason || "paused from dashboard"); break;
        }
      }
    }
    return { state: s.state, reason, status: null, past: true };
  }
  return { state: snap.state || "idle", reason: snap.reason || "", status: snap.status || null, past: false };
}
const shownText = new Map();
function setText(id, text) { if (shownText.get(id) !== text) { shownText.set(id, text); $(id).textContent = text; } }
function setHTML(id, html) { const k = "html:" + id; if (shownText.get(k) !== html) { shownText.set(k, html); $(id).innerHTML = html; } }
function fmt(x, d) { return x === null || x === undefined || Number.isNaN(x) ? "—" : Number(x).toFixed(d); }
function fmtPair(v, scale, d, unit) { return v ? `${fmt(v[0] * scale, d)}, ${fmt(v[1] * scale, d)} ${unit}` : "—"; }

function updateText() {
  const i = cursorIndex();
  const s = i >= 0 ? store.samples[i] : null;
  if (s) {
    setText("v-t", `${fmt(s.t, 3)} s`);
    setText("v-k", String(s.k));
    setText("v-b", fmtPair(s.B, 1e3, 3, "mT"));
    setText("v-i", fmtPair(s.I, 1, 3, "A"));
    setText("v-duty", fmtPair(s.duty, 1, 3, ""));
    setText("v-pose", s.pose ? `x ${fmt(s.pose[0] * 1e3, 3)} mm, y ${fmt(s.pose[1] * 1e3, 3)} mm, θ ${s.pose.slice(2).map((a) => fmt(a, 2)).join(", ")} rad` : "lost / no camera");
    setText("v-conf", fmt(s.conf, 2));
    setText("v-age", s.frame_age === null || s.frame_age === undefined ? "—" : `${fmt(s.frame_age * 1e3, 1)} ms`);
    const shown = JSON.stringify({ k: s.k, t: s.t, I: s.I, B: s.B, duty: s.duty, state: s.state, wall: s.wall });
    if ($("shown").dataset.sample !== shown) $("shown").dataset.sample = shown;
  }
  // lateness over the last 10 s of loop time (up to the cursor)
  if (s) {
    const j0 = lowerBound(store.samples, s.t - 10), lags = [];
    for (let j = j0; j <= i; j++) lags.push(store.samples[j].lag * 1e3);
    const per = store.info.rate_hz ? 1e3 / store.info.rate_hz : Infinity;
    const late = lags.filter((x) => x > per).length;
    setText("v-lag", `now ${fmt(s.lag * 1e3, 3)} ms; last 10 s p99 ${fmt(percentile(lags, 99), 3)} ms, max ${fmt(Math.max(...lags), 3)} ms, late periods ${late}`);
    setText("lag-note", `p99 ${fmt(percentile(lags, 99), 2)} ms`);
  }
  const st = shownState();
  const badge = $("state");
  const label = st.state === "paused" ? "PAUSED" : String(st.state).toUpperCase();
  setText("state", label);
  if (badge.dataset.state !== st.state) badge.dataset.state = st.state;
  const cls = "state state-" + st.state + (st.status ? " status-" + st.status : "");
  if (badge.className !== cls) badge.className = cls;
  let reason = st.reason;
  if (st.state === "paused") reason = (reason === "tracking lost" ? "by the tracking suspender: " : "by the user: ") + (reason || "pause requested");
  setText("reason", (st.past ? `at t = ${fmt(s.t, 3)} s` + (reason ? ", " : "") : "") + (reason || ""));
  if ($("reason").dataset.reason !== (st.reason || "")) $("reason").dataset.reason = st.reason || "";
  setText("status", st.status ? `status ${st.status}` : "");
  if ($("status").dataset.status !== (st.status || "")) $("status").dataset.status = st.status || "";
  // link health
  const lh = store.snapshot.link_health || {};
  const keys = Object.keys(lh);
  if (keys.length) {
    let html = "";
    for (let j = 0; j < keys.length; j += 2) {
      html += "<tr>" + [keys[j], keys[j + 1]].map((k) => k === undefined ? "<th></th><td></td>" :
        `<th>${esc(k.replace(/_/g, " "))}</th><td data-key="${esc(k)}">${esc(String(lh[k] === null ? "—" : lh[k]))}</td>`).join("") + "</tr>";
    }
    setHTML("health", html);
  }
  // events (newest first)
  const evs = store.events.slice(-9).reverse();
  setHTML("events", evs.map((e) => `<li><span class="mono">${e.t === null || e.t === undefined ? "" : fmt(e.t, 3) + " s"}</span> <b>${esc(e.kind)}</b> ${esc(eventText(e))}</li>`).join(""));
  // header statistics
  const rate = rateOver(stats.updateTimes, 2.0), lat = stats.latDraw.slice(-100);
  const fr = rateOver(stats.frameTimes, 2.0);
  setText("viewstats", store.mode === "replay" ? `replay: ${store.samples.length} samples` :
    `view ${fmt(rate, 1)} Hz · latency ${fmt(percentile(lat, 50) * 1e3, 0)} ms (p95 ${fmt(percentile(lat, 95) * 1e3, 0)}) · camera ${fmt(fr, 1)} fps` +
    (store.snapshot.dropped ? ` · ${store.snapshot.dropped} dropped` : ""));
  // slider
  const n = store.samples.length, sl = $("scrub");
  if (sl.disabled !== (n === 0)) sl.disabled = n === 0;
  if (sl.max !== String(Math.max(0, n - 1))) sl.max = String(Math.max(0, n - 1));
  if (i >= 0 && sl.value !== String(i)) sl.value = String(i);
  setText("scrub-label", s ? `t = ${fmt(s.t, 3)} s · sample ${i + 1} of ${n}` : "time —");
  const hideFollow = !(store.mode === "live" && store.cursor !== null && !isStopped());
  if ($("btn-follow").hidden !== hideFollow) $("btn-follow").hidden = hideFollow;
  setText("cam-note", camNote());
  updateButtons();
}
function eventText(e) {
  const skip = new Set(["type", "kind", "t", "srv", "run"]);
  return Object.entries(e).filter(([k]) => !skip.has(k)).map(([k, v]) => `${k}=${typeof v === "object" ? JSON.stringify(v) : v}`).join(" ").slice(0, 120);
}
function esc(s) { return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c])); }
function updateButtons() {
  const live = store.mode === "live" && ws && ws.readyState === WebSocket.OPEN;
  const state = store.snapshot.state || "idle";
  const on = live && state !== "stopped";
  const set = (id, v) => { if ($(id).disabled !== v) $(id).disabled = v; };
  set("btn-stop", !on);
  set("btn-pause", !(on && state !== "paused"));
  set("btn-resume", !(on && state === "paused"));
}
function camNote() {
  if (showFrame()) {
    const h = store.frameHeader;
    return `frame t = ${fmt(h.t, 3)} s` + (h.pose ? (h.pose.lost ? ` · LOST (${h.pose.reason})` : ` · confidence ${fmt(h.pose.conf, 2)}`) : "");
  }
  return store.mode === "replay" ? "records hold no frames: the tracked pose at the cursor" :
    (store.cursor !== null ? "the tracked pose at the cursor" : "waiting for a frame");
}
function showFrame() { return store.frame && store.frameHeader && store.cursor === null && store.mode === "live"; }

// ------------------------------------------------------------------ drawing
let drawQueued = false;
function requestDraw() { if (!drawQueued) { drawQueued = true; requestAnimationFrame(draw); } }
let lastSlow = 0, lastCamKey = "";
function draw() {
  drawQueued = false;
  const tDraw = performance.now();
  updateText();
  // the camera when its picture changes; path and lateness at most 10 times a second while
  // following a live run (each full redraw otherwise)
  const following = store.mode === "live" && store.cursor === null && !isStopped();
  const camKey = `${stats.frames}|${store.cursor}|${store.samples.length > 0}|${showFrame()}|${following ? "" : store.samples.length}`;
  if (camKey !== lastCamKey) { lastCamKey = camKey; drawCamera(); }
  const slow = !following || tDraw - lastSlow >= 100;
  if (slow) { lastSlow = tDraw; drawPath(); }
  const i = cursorIndex(), s = i >= 0 ? store.samples[i] : null, n = store.samples.length;
  let t0 = 0, t1 = 1, cur = null;
  if (n) {
    if (store.mode === "live" && store.cursor === null && !isStopped()) {
      t1 = Math.max(store.samples[n - 1].t, LIVE_WINDOW_S * 0.2); t0 = Math.max(0, t1 - LIVE_WINDOW_S);
    } else { t0 = store.samples[0].t; t1 = Math.max(store.samples[n - 1].t, t0 + 1e-3); cur = s ? s.t : null; }
  }
  timePlot($("plot-field"), [{ label: "Bx", color: COLORS.x, get: (q) => q.B && q.B[0] * 1e3 },
                             { label: "By", color: COLORS.y, get: (q) => q.B && q.B[1] * 1e3 }], t0, t1, cur);
  timePlot($("plot-current"), [{ label: "Ix", color: COLORS.x, get: (q) => q.I && q.I[0] },
                               { label: "Iy", color: COLORS.y, get: (q) => q.I && q.I[1] }], t0, t1, cur);
  if (slow) timePlot($("plot-lag"), [{ label: "lateness", color: COLORS.lag, get: (q) => q.lag * 1e3 }], t0, t1, cur, 0);
  if (stats.pendingDraw) { pushBounded(stats.latDraw, wallNow() - stats.pendingDraw.born, 2000); stats.pendingDraw = null; }
  pushBounded(stats.drawMs, performance.now() - tDraw, 400);
}
function fitCanvas(c) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(50, Math.round(c.clientWidth * dpr)), h = Math.max(50, Math.round(c.clientHeight * dpr));
  if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  return [g, c.clientWidth, c.clientHeight];
}
function niceStep(span, n) {
  const raw = span / Math.max(1, n), p = Math.pow(10, Math.floor(Math.log10(raw))), f = raw / p;
  return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * p;
}
function ticks(lo, hi, n) {
  const st = niceStep(hi - lo, n), out = [];
  for (let v = Math.ceil(lo / st) * st; v <= hi + st * 1e-9; v += st) out.push(Math.abs(v) < st * 1e-9 ? 0 : v);
  return out;
}
function tickLabel(v, step) { const d = Math.max(0, -Math.floor(Math.log10(step) + 1e-9)); return v.toFixed(d); }

function timePlot(c, series, t0, t1, cursorT, yMinFixed) {
  const [g, W, H] = fitCanvas(c);
  g.clearRect(0, 0, W, H);
  const L = 52, R = 10, T = 8, B = 22, pw = W - L - R, ph = H - T - B;
  const S = store.samples, a = lowerBound(S, t0), b = lowerBound(S, t1 + 1e-9);
  let lo = Infinity, hi = -Infinity;
  for (let j = a; j < b; j++) for (const se of series) { const v = se.get(S[j]); if (v !== null && v !== undefined && Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; } }
  if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
  if (yMinFixed !== undefined) lo = Math.min(lo, yMinFixed);
  if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
  const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
  if (yMinFixed !== undefined) lo = Math.max(lo, yMinFixed);
  const X = (t) => L + (t - t0) / (t1 - t0) * pw, Y = (v) => T + (hi - v) / (hi - lo) * ph;
  g.font = "11px system-ui, sans-serif"; g.textBaseline = "middle";
  const ys = ticks(lo, hi, 4), ystep = ys.length > 1 ? ys[1] - ys[0] : 1;
  for (const v of ys) { g.strokeStyle = v === 0 ? "#bbb" : COLORS.grid; g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(L + pw, Y(v)); g.stroke();
    g.fillStyle = COLORS.axis; g.textAlign = "right"; g.fillText(tickLabel(v, ystep), L - 5, Y(v)); }
  const xs = ticks(t0, t1, 6), xstep = xs.length > 1 ? xs[1] - xs[0] : 1;
  g.textAlign = "center"; g.textBaseline = "top";
  for (const v of xs) { g.strokeStyle = COLORS.grid; g.beginPath(); g.moveTo(X(v), T); g.lineTo(X(v), T + ph); g.stroke();
    g.fillStyle = COLORS.axis; g.fillText(tickLabel(v, xstep), X(v), T + ph + 4); }
  g.strokeStyle = "#999"; g.strokeRect(L, T, pw, ph);
  g.save(); g.beginPath(); g.rect(L, T, pw, ph); g.clip();
  for (const se of series) {
    g.strokeStyle = se.color; g.lineWidth = 1.5; g.beginPath();
    const n = b - a, env = n > 2 * pw;
    let started = false, col = -1, cmin = 0, cmax = 0;
    const flush = () => { if (col < 0) return; const x = L + col; if (!started) { g.moveTo(x, Y(cmin)); started = true; } else g.lineTo(x, Y(cmin)); g.lineTo(x, Y(cmax)); };
    for (let j = a; j < b; j++) {
      const v = se.get(S[j]);
      if (v === null || v === undefined || !Number.isFinite(v)) { if (!env) started = false; continue; }
      if (env) {
        const cc = Math.floor(X(S[j].t) - L);
        if (cc !== col) { flush(); col = cc; cmin = v; cmax = v; } else { cmin = Math.min(cmin, v); cmax = Math.max(cmax, v); }
      } else if (!started) { g.moveTo(X(S[j].t), Y(v)); started = true; } else g.lineTo(X(S[j].t), Y(v));
    }
    if (env) flush();
    g.stroke();
  }
  if (cursorT !== null && cursorT !== undefined) { g.strokeStyle = "#000"; g.setLineDash([3, 3]); g.beginPath(); g.moveTo(X(cursorT), T); g.lineTo(X(cursorT), T + ph); g.stroke(); g.setLineDash([]); }
  g.restore();
  // legend (on a white box, top left)
  if (series.length > 1) {
    g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(L + 3, T + 3, 46 * series.length + 4, 15);
    g.textAlign = "left"; g.textBaseline = "middle"; let lx = L + 8;
    for (const se of series) { g.fillStyle = se.color; g.fillRect(lx, T + 9, 14, 3); g.fillStyle = "#222"; g.fillText(se.label, lx + 18, T + 10); lx += 46; }
  }
}

function drawPath() {
  const c = $("path"), [g, W, H] = fitCanvas(c);
  g.clearRect(0, 0, W, H);
  const S = store.samples, i = cursorIndex(), wp = store.info.waypoints_m;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const inc = (p) => { if (!p) return; x0 = Math.min(x0, p[0]); x1 = Math.max(x1, p[0]); y0 = Math.min(y0, p[1]); y1 = Math.max(y1, p[1]); };
  const step = Math.max(1, Math.floor(S.length / 4000));
  for (let j = 0; j < S.length; j += step) inc(S[j]._c);
  if (wp) for (const p of wp) inc([p[0] * 1e3, p[1] * 1e3]);
  const cur = i >= 0 ? S[i] : null;
  if (cur && cur._pts) for (const p of cur._pts) inc(p);
  if (!Number.isFinite(x0)) { x0 = -5; x1 = 5; y0 = -5; y1 = 5; }
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const L = 40, R = 10, T = 10, B = 28, pw = W - L - R, ph = H - T - B;
  let span = Math.max(x1 - x0, (y1 - y0) * pw / ph, 4) * 1.15;
  const sc = pw / span, spanY = ph / sc;
  const X = (x) => L + pw / 2 + (x - cx) * sc, Y = (y) => T + ph / 2 - (y - cy) * sc;
  g.font = "11px system-ui, sans-serif";
  const xs = ticks(cx - span / 2, cx + span / 2, 6), ys = ticks(cy - spanY / 2, cy + spanY / 2, 6);
  const st = xs.length > 1 ? xs[1] - xs[0] : 1;
  g.textAlign = "center"; g.textBaseline = "top";
  for (const v of xs) { g.strokeStyle = COLORS.grid; g.beginPath(); g.moveTo(X(v), T); g.lineTo(X(v), T + ph); g.stroke(); g.fillStyle = COLORS.axis; g.fillText(tickLabel(v, st), X(v), T + ph + 4); }
  g.textAlign = "right"; g.textBaseline = "middle";
  for (const v of ys) { g.strokeStyle = COLORS.grid; g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(L + pw, Y(v)); g.stroke(); g.fillStyle = COLORS.axis; g.fillText(tickLabel(v, st), L - 4, Y(v)); }
  g.textAlign = "center"; g.textBaseline = "top"; g.fillText("x [mm]", L + pw / 2, T + ph + 15);
  g.strokeStyle = "#999"; g.strokeRect(L, T, pw, ph);
  g.save(); g.beginPath(); g.rect(L, T, pw, ph); g.clip();
  if (wp && wp.length) {
    g.strokeStyle = COLORS.plan; g.lineWidth = 2; g.setLineDash([6, 4]); g.beginPath();
    wp.forEach((p, j) => { const x = X(p[0] * 1e3), y = Y(p[1] * 1e3); if (j) g.lineTo(x, y); else g.moveTo(x, y); });
    g.stroke(); g.setLineDash([]);
    g.fillStyle = COLORS.plan;
    wp.forEach((p) => { g.beginPath(); g.arc(X(p[0] * 1e3), Y(p[1] * 1e3), 3.5, 0, 2 * Math.PI); g.fill(); });
  }
  // measured path up to the cursor
  g.strokeStyle = COLORS.path; g.lineWidth = 2; g.beginPath();
  let started = false;
  for (let j = 0; j <= i; j += (i - j > step ? step : 1)) {
    const p = S[j]._c; if (!p) { started = false; continue; }
    if (!started) { g.moveTo(X(p[0]), Y(p[1])); started = true; } else g.lineTo(X(p[0]), Y(p[1]));
  }
  g.stroke();
  const first = S.find((q) => q._c);
  if (first) { g.fillStyle = "#fff"; g.strokeStyle = COLORS.path; g.beginPath(); g.arc(X(first._c[0]), Y(first._c[1]), 4, 0, 2 * Math.PI); g.fill(); g.stroke(); }
  if (cur && cur._pts) drawLinks(g, cur._pts.map((p) => [X(p[0]), Y(p[1])]), 3);
  g.restore();
  // legend
  g.textAlign = "left"; g.textBaseline = "middle"; g.fillStyle = COLORS.path; g.fillRect(L + 8, T + 10, 16, 3);
  g.fillStyle = "#222"; g.fillText("measured", L + 28, T + 11);
  if (wp && wp.length) { g.fillStyle = COLORS.plan; g.fillRect(L + 90, T + 10, 16, 3); g.fillStyle = "#222"; g.fillText("waypoints", L + 110, T + 11); }
}
function drawLinks(g, px, w) {
  g.strokeStyle = COLORS.link; g.lineWidth = w; g.lineCap = "round"; g.beginPath();
  px.forEach((p, j) => { if (j) g.lineTo(p[0], p[1]); else g.moveTo(p[0], p[1]); }); g.stroke();
  g.fillStyle = COLORS.joint; for (const p of px.slice(1)) { g.beginPath(); g.arc(p[0], p[1], w + 1, 0, 2 * Math.PI); g.fill(); }
  g.fillStyle = COLORS.head; g.beginPath(); g.arc(px[0][0], px[0][1], w + 2.5, 0, 2 * Math.PI); g.fill();
}

function drawCamera() {
  const c = $("camera"), g = c.getContext("2d");
  const info = store.info, ppm = info.px_per_mm || 10, org = info.origin_px || [c.width / 2, c.height / 2];
  if (showFrame()) {
    const f = store.frame;
    if (c.width !== f.width || c.height !== f.height) { c.width = f.width; c.height = f.height; }
    g.drawImage(f, 0, 0);
  } else {
    g.fillStyle = "#cfd3d8"; g.fillRect(0, 0, c.width, c.height);
    g.strokeStyle = "#bfc4ca"; g.lineWidth = 1;
    for (let u = org[0] % (5 * ppm); u < c.width; u += 5 * ppm) { g.beginPath(); g.moveTo(u, 0); g.lineTo(u, c.height); g.stroke(); }
    for (let v = org[1] % (5 * ppm); v < c.height; v += 5 * ppm) { g.beginPath(); g.moveTo(0, v); g.lineTo(c.width, v); g.stroke(); }
  }
  const toPx = (p) => [org[0] + ppm * p[0], org[1] - ppm * p[1]];
  // trail of the measured path (last 20 s) in image coordinates
  const S = store.samples, i = cursorIndex();
  if (i >= 0) {
    const j0 = lowerBound(S, S[i].t - 20);
    g.strokeStyle = "rgba(31,119,180,0.85)"; g.lineWidth = 2; g.beginPath(); let st = false;
    for (let j = j0; j <= i; j++) { const p = S[j]._c; if (!p) { st = false; continue; } const q = toPx(p); if (!st) { g.moveTo(q[0], q[1]); st = true; } else g.lineTo(q[0], q[1]); }
    g.stroke();
  }
  let px = null, conf = null, lost = false, reason = "";
  if (showFrame()) {
    const pose = store.frameHeader.pose;
    if (pose) { px = pose.joints_px && pose.joints_px.length && pose.joints_px[0][0] !== null ? pose.joints_px : null; conf = pose.conf; lost = pose.lost; reason = pose.reason; }
  } else if (i >= 0) {
    const s = S[i]; if (s._pts) px = s._pts.map(toPx); conf = s.conf; lost = !s.pose;
  }
  if (px && !lost) {
    g.save(); g.strokeStyle = "rgba(0,220,255,0.9)"; g.lineWidth = 2; g.beginPath();
    px.forEach((p, j) => { if (j) g.lineTo(p[0], p[1]); else g.moveTo(p[0], p[1]); }); g.stroke();
    g.fillStyle = COLORS.joint; for (const p of px.slice(1)) { g.beginPath(); g.arc(p[0], p[1], 4, 0, 2 * Math.PI); g.fill(); }
    g.fillStyle = "#22dd44"; g.beginPath(); g.arc(px[0][0], px[0][1], 6, 0, 2 * Math.PI); g.fill();
    // label the head on the side away from its link
    const dx = px[0][0] - px[1 % px.length][0], dy = px[0][1] - px[1 % px.length][1], dn = Math.hypot(dx, dy) || 1;
    g.fillStyle = "#000"; g.font = "bold 12px system-ui, sans-serif"; g.textAlign = "center"; g.textBaseline = "middle";
    g.fillText("head", px[0][0] + 20 * dx / dn, px[0][1] + 14 * dy / dn);
    g.textAlign = "left";
    g.restore();
  }
  // confidence
  g.font = "bold 16px system-ui, sans-serif"; g.textAlign = "left"; g.textBaseline = "top";
  const text = lost ? `tracking LOST ${reason ? "(" + reason + ")" : ""}` : (conf === null || conf === undefined ? "no pose" : `confidence ${fmt(conf, 2)}`);
  g.fillStyle = "rgba(255,255,255,0.8)"; g.fillRect(8, 8, g.measureText(text).width + 12, 24);
  g.fillStyle = lost ? "#c00" : "#111"; g.fillText(text, 14, 12);
  // scale bar: 5 mm
  const bar = 5 * ppm; g.fillStyle = "rgba(255,255,255,0.8)"; g.fillRect(c.width - bar - 26, c.height - 34, bar + 18, 26);
  g.fillStyle = "#111"; g.fillRect(c.width - bar - 17, c.height - 16, bar, 4); g.font = "12px system-ui, sans-serif";
  g.fillText("5 mm", c.width - bar - 17, c.height - 31);
}

// ------------------------------------------------------------------ wiring
$("btn-stop").addEventListener("click", () => control("stop"));
$("btn-pause").addEventListener("click", () => control("pause"));
$("btn-resume").addEventListener("click", () => control("resume"));
$("scrub").addEventListener("input", (e) => setCursor(Number(e.target.value)));
$("btn-follow").addEventListener("click", () => setCursor(null));
window.addEventListener("resize", requestDraw);
setInterval(requestDraw, 500); // rates and "ages" go on when nothing arrives
connect();
