// The AROA operator console: draws what the server sends, sends what the operator asks.
"use strict";
(() => {
  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const MARK = { S: "\u2713", F: "\u2715", R: "*", "-": "-" };
  const state = {};            // the parts the server has sent (deltas merged)
  const path = [];             // the path driven, [x, y]
  let tree = [];               // [uid, name, kind, depth]
  let footprint = [0.305, 0.343], zones = [];
  let readOnly = true, ended = false, ws = null, nextId = 1, retry = 500;
  let mapImg = null, mapMeta = null, pending = null;
  const view = { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity };
  const stats = { states: 0, depths: 0, maps: 0, bytes: 0, draws: 0, opened: 0 };
  window.aroaConsole = { stats, state, path, toPx: (x, y) => (toPx ? toPx(x, y) : null) };

  function connect() {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    ws = new WebSocket(`${proto}://${location.host}/ws?token=${encodeURIComponent(token)}`);
    ws.onopen = () => { retry = 500; stats.opened += 1; $("link-state").textContent = "connected"; };
    ws.onmessage = (ev) => { stats.bytes += ev.data.length; receive(JSON.parse(ev.data)); };
    ws.onclose = () => {
      $("link-state").textContent = ended ? "mission over" : "disconnected: retrying";
      if (!ended) { setTimeout(connect, retry); retry = Math.min(retry * 2, 5000); }
    };
  }

  function receive(msg) {
    if (msg.type === "hello") {
      readOnly = msg.read_only; tree = msg.tree; footprint = msg.footprint; zones = msg.zones || [];
      $("mission").textContent = msg.mission ? `\u2014 ${msg.mission}` : "";
      document.querySelectorAll(".operator-only").forEach((el) => { el.hidden = readOnly; });
      $("watch-only").hidden = !readOnly;
      buildTree();
    } else if (msg.type === "state") {
      stats.states += 1;
      Object.assign(state, msg.set);
      path.push(...msg.path);
      addEvents(msg.events);
      if (msg.set.nodes) drawTree();
      if (msg.set.route) drawWaypoints();
      if ("fleet" in msg.set) drawFleet(msg.set.fleet);
      drawTelemetry();
      if (msg.set.end) showEnd(msg.set.end);
      requestDraw();
    } else if (msg.type === "depth") {
      stats.depths += 1;
      $("depth").src = msg.img;
      $("depth").dataset.seq = msg.seq;
    } else if (msg.type === "map") {
      stats.maps += 1;
      const img = new Image();
      img.onload = () => { mapImg = img; mapMeta = msg; requestDraw(); };
      img.src = msg.img;
    } else if (msg.type === "reply") {
      const r = $("reply");
      r.textContent = msg.text;
      r.className = msg.ok ? "good" : "bad";
      r.setAttribute("role", msg.ok ? "status" : "alert");
    }
  }

  function send(op, extra) {
    if (!ws || ws.readyState !== WebSocket.OPEN) { receive({ type: "reply", ok: false, text: "not connected" }); return; }
    ws.send(JSON.stringify(Object.assign({ op, id: nextId++ }, extra || {})));
  }

  // ---------------------------------------------------------------- tree, telemetry, events
  function buildTree() {
    const ul = $("tree");
    ul.textContent = "";
    for (const [uid, name, kind, depth] of tree) {
      const li = document.createElement("li");
      li.id = `node-${uid}`;
      li.style.paddingLeft = `${depth * 1.1}em`;
      li.dataset.status = "-";
      li.title = kind;
      li.innerHTML = `<span class="mark">-</span> <span class="name"></span> <span class="fb"></span>`;
      li.querySelector(".name").textContent = name;
      ul.appendChild(li);
    }
  }

  function drawTree() {
    for (const [uid, status, feedback] of state.nodes) {
      const li = document.getElementById(`node-${uid}`);
      if (!li) continue;
      if (li.dataset.status !== status) {
        li.dataset.status = status;
        li.querySelector(".mark").textContent = MARK[status] || "-";
      }
      const fb = status === "-" ? "" : feedback;
      const el = li.querySelector(".fb");
      if (el.textContent !== fb) el.textContent = fb;
    }
  }

  const fmt = (v, d = 2) => (v === null || v === undefined ? "\u2014" : Number(v).toFixed(d));
  const okText = (part) => (part ? (part.ok ? "ok" : `NOT OK: ${part.reason}`) : "\u2014");

  function drawTelemetry() {
    const s = state, t = s.telemetry, rows = [];
    rows.push(["time", s.clock ? `${fmt(s.clock.t, 1)} s, tick ${s.clock.tick}` : "\u2014"]);
    rows.push(["pose", s.pose ? `x ${fmt(s.pose[0])} m, y ${fmt(s.pose[1])} m, heading ${fmt(s.pose[2], 1)}\u00b0` +
               (t && !t.pose_valid ? " (NOT VALID)" : "") : "\u2014"]);
    const loc = s.localisation;
    if (loc) rows.push(["localisation", loc.state === "off" ? "off (odometry alone)" :
      `${loc.state}, \u00b1${fmt(Math.max(loc.sigma[0], loc.sigma[1]))} m \u00b1${fmt(loc.sigma[2], 1)}\u00b0` +
      (loc.reason ? `: ${loc.reason}` : ""), loc.state === "lost" || loc.state === "degraded"]);
    rows.push(["speed", s.speed ? `${fmt(s.speed[0])} m/s, turn ${fmt(s.speed[1], 1)}\u00b0/s` : "\u2014"]);
    if (s.command) {
      rows.push(["command sent", `${s.command.sent} (#${s.command.seq})`]);
      rows.push(["requested", s.command.request ? `${s.command.request}: ${s.command.why}` : "\u2014"]);
    }
    rows.push(["rover state", t ? `${t.state}, telemetry ${fmt(t.age, 2)} s old` : "\u2014"]);
    rows.push(["link", okText(s.link), s.link && !s.link.ok]);
    rows.push(["camera", okText(s.camera) + (s.camera && s.camera.dropped ? `, ${s.camera.dropped} dropped` : ""),
               s.camera && !s.camera.ok]);
    if (s.scan) rows.push(["scan", `${s.scan.blind ? "BLIND, " : ""}valid ${fmt(100 * s.scan.valid, 0)} %, nearest ${fmt(s.scan.nearest)} m`, s.scan.blind]);
    if (t) {
      const names = ["front right", "front left", "down right", "down left"];
      rows.push(["IR rangers", t.ir.length ? t.ir.map((r, i) => `${names[i] || i} ${r === null ? "none" : fmt(r) + " m"}`).join(", ") : "\u2014"]);
      rows.push(["faults", t.faults.length ? t.faults.join(", ") : "none", t.faults.length > 0]);
    }
    if (s.flags) {
      rows.push(["mode", (s.flags.paused ? "PAUSED" : "running") + (s.flags.avoiding ? ", avoiding" : ""), s.flags.paused]);
      if (s.flags.unsafe) rows.push(["unsafe", s.flags.unsafe, true]);
      const patrol = s.route && s.route.patrol;
      if (patrol && patrol.laps !== 1) {
        rows.push(["patrol", `lap ${patrol.lap + 1}` + (patrol.laps === null ? " (until stopped)" : ` of ${patrol.laps}`) + `, ${patrol.lap} done`]);
      }
      if (s.flags.abort) rows.push(["abort", s.flags.abort, true]);
      const pause = $("pause");
      const label = s.flags.paused ? "Resume" : "Pause";
      if (pause.textContent !== label) pause.textContent = label;
    }
    // Rows are made once and then only their text changes: cheap on a phone at 15 Hz.
    const dl = $("telemetry");
    const shown = new Set(rows.map((r) => r[0]));
    for (const [k, dd] of telemetryRows) if (!shown.has(k)) { dd.textContent = "\u2014"; dd.className = ""; }
    for (const [k, v, bad] of rows) {
      let dd = telemetryRows.get(k);
      if (!dd) {
        const dt = document.createElement("dt"); dt.textContent = k;
        dd = document.createElement("dd");
        dl.append(dt, dd); telemetryRows.set(k, dd);
      }
      if (dd.textContent !== v) dd.textContent = v;
      const cls = bad ? "bad-text" : "";
      if (dd.className !== cls) dd.className = cls;
    }
  }
  const telemetryRows = new Map();

  // The rovers on the ROS 2 router: each node of the aroa kind by its namespace, this run marked.
  function drawFleet(fleet) {
    const note = $("fleet-note"), ul = $("fleet");
    ul.replaceChildren();
    if (!fleet) { note.textContent = "ROS 2 is off (aroa run --ros2)."; return; }
    const n = fleet.rovers.length;
    note.textContent = fleet.ended ? `The ROS 2 bridge has ended: the last seen, ${n} rover(s).` :
      `${n} rover(s) on the router.`;
    for (const r of fleet.rovers) {
      const li = document.createElement("li");
      li.textContent = r.namespace + (r.own ? " (this run)" : "");
      li.dataset.namespace = r.namespace;
      li.title = `Zenoh session ${r.zid}`;
      if (r.own) li.className = "own";
      ul.append(li);
    }
  }

  function addEvents(events) {
    const ol = $("events");
    for (const [t, kind, text] of events) {
      const li = document.createElement("li");
      li.textContent = `${Number(t).toFixed(1)} s  ${kind}: ${text}`;
      ol.prepend(li);
    }
    while (ol.children.length > 300) ol.lastChild.remove();
  }

  function drawWaypoints() {
    const ol = $("waypoints"), sel = $("which");
    const keep = sel.value;
    ol.textContent = ""; sel.textContent = "";
    let own = 0;
    for (const [x, y, inserted, asks] of state.route.points) {
      const li = document.createElement("li");
      li.textContent = `(${fmt(x)}, ${fmt(y)})` + (inserted ? " inserted by the avoidance" : "") + (asks ? `: ${asks}` : "");
      if (inserted) li.className = "inserted";
      ol.appendChild(li);
      if (!inserted) {
        const o = document.createElement("option");
        o.value = String(own); o.textContent = `${own + 1}: (${fmt(x)}, ${fmt(y)})`;
        sel.appendChild(o); own += 1;
      }
    }
    if (keep && Number(keep) < own) sel.value = keep;
  }

  function showEnd(end) {
    ended = true;
    const p = $("ended");
    p.hidden = false;
    p.textContent = `Mission over: ${end.reason}`;
    document.querySelectorAll(".operator-only button").forEach((b) => { b.disabled = true; });
  }

  // ---------------------------------------------------------------- the map
  const canvas = $("map"), ctx = canvas.getContext("2d");
  let toPx = null, toWorld = null;

  function extend(x, y, margin) {
    view.x0 = Math.min(view.x0, x - margin); view.x1 = Math.max(view.x1, x + margin);
    view.y0 = Math.min(view.y0, y - margin); view.y1 = Math.max(view.y1, y + margin);
  }

  function fitCanvas() {
    const w = Math.round(canvas.clientWidth * (window.devicePixelRatio || 1));
    if (w > 0 && canvas.width !== w) { canvas.width = w; canvas.height = w; }
  }

  // At most one drawing per display frame, none while the page is hidden.
  let drawPending = false;
  function requestDraw() {
    if (drawPending) return;
    drawPending = true;
    requestAnimationFrame(() => { drawPending = false; drawMap(); });
  }

  function drawMap() {
    if (!state.route) return;
    fitCanvas();
    // The view only grows: a steady picture, with the route, the rover and the map in it.
    const pose = state.pose;
    if (pose) extend(pose[0], pose[1], 0.6);
    for (const [x, y] of state.route.points) extend(x, y, 0.4);
    for (const [x, y] of state.route.reached) extend(x, y, 0.4);
    if (pending) extend(pending[0], pending[1], 0.3);
    const W = canvas.width, H = canvas.height;
    const span = Math.max(view.x1 - view.x0, view.y1 - view.y0, 2.5);
    const scale = Math.min(W, H) / span;
    const cx = (view.x0 + view.x1) / 2, cy = (view.y0 + view.y1) / 2;
    toPx = (x, y) => [W / 2 + (x - cx) * scale, H / 2 - (y - cy) * scale];
    toWorld = (px, py) => [cx + (px - W / 2) / scale, cy - (py - H / 2) / scale];
    ctx.fillStyle = "#777"; ctx.fillRect(0, 0, W, H);
    if (mapImg && mapMeta) {
      const [ox, oy] = mapMeta.origin, r = mapMeta.resolution, [gh, gw] = mapMeta.shape;
      const [px, py] = toPx(ox, oy + gh * r);
      ctx.imageSmoothingEnabled = false;
      ctx.drawImage(mapImg, px, py, gw * r * scale, gh * r * scale);
      canvas.dataset.mapStamp = String(mapMeta.stamp);
    }
    grid(scale, W, H);
    // The mission's zones: keepout red, slow orange, shaded under the route.
    for (const z of zones) {
      const colour = z.type === "keepout" ? "220,60,60" : "240,170,0";
      ctx.fillStyle = `rgba(${colour},0.3)`; ctx.strokeStyle = `rgb(${colour})`; ctx.lineWidth = 2; ctx.beginPath();
      z.polygon.forEach(([x, y], i) => { const [a, b] = toPx(x, y); if (i) ctx.lineTo(a, b); else ctx.moveTo(a, b); });
      ctx.closePath(); ctx.fill(); ctx.stroke();
    }
    canvas.dataset.zones = String(zones.length);
    // The path driven.
    if (path.length > 1) {
      ctx.strokeStyle = "#7fffd4"; ctx.lineWidth = Math.max(2, W / 300); ctx.beginPath();
      path.forEach(([x, y], i) => { const [a, b] = toPx(x, y); if (i) ctx.lineTo(a, b); else ctx.moveTo(a, b); });
      ctx.stroke();
    }
    // The route ahead, from the rover.
    const pts = state.route.points;
    if (pts.length) {
      ctx.strokeStyle = "#4aa3ff"; ctx.setLineDash([8, 6]); ctx.lineWidth = Math.max(2, W / 400); ctx.beginPath();
      if (pose) { const [a, b] = toPx(pose[0], pose[1]); ctx.moveTo(a, b); }
      for (const [x, y] of pts) { const [a, b] = toPx(x, y); ctx.lineTo(a, b); }
      ctx.stroke(); ctx.setLineDash([]);
    }
    const dot = Math.max(5, W / 90);
    for (const [x, y] of state.route.reached) disc(x, y, dot * 0.7, "#2e6da4");
    let own = 0;
    for (const [x, y, inserted] of pts) {
      disc(x, y, dot, inserted ? "#ff9f1a" : "#4aa3ff");
      if (!inserted) { label(x, y, String(++own), dot); }
    }
    if (pending) cross(pending[0], pending[1], dot * 1.4);
    if (pose) rover(pose, scale);
    scaleBar(scale, W, H);
    stats.draws += 1;
    canvas.dataset.draws = String(stats.draws);
  }

  function grid(scale, W, H) {
    const step = niceStep(80 / scale);
    const [x0, y1] = toWorld(0, 0), [x1, y0] = toWorld(W, H);
    ctx.strokeStyle = "rgba(255,255,255,0.12)"; ctx.lineWidth = 1; ctx.beginPath();
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) { const [a] = toPx(x, 0); ctx.moveTo(a, 0); ctx.lineTo(a, H); }
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) { const [, b] = toPx(0, y); ctx.moveTo(0, b); ctx.lineTo(W, b); }
    ctx.stroke();
  }

  function niceStep(target) {
    for (const s of [0.05, 0.1, 0.2, 0.25, 0.5, 1, 2, 5, 10, 20, 50]) if (s >= target) return s;
    return 100;
  }

  function disc(x, y, r, colour) {
    const [a, b] = toPx(x, y);
    ctx.fillStyle = colour; ctx.beginPath(); ctx.arc(a, b, r, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.stroke();
  }

  function label(x, y, text, r) {
    const [a, b] = toPx(x, y);
    ctx.fillStyle = "#fff"; ctx.font = `${Math.round(r * 2.2)}px system-ui`; ctx.fillText(text, a + r * 1.3, b - r * 1.3);
  }

  function cross(x, y, r) {
    const [a, b] = toPx(x, y);
    ctx.strokeStyle = "#ff3df5"; ctx.lineWidth = 3; ctx.beginPath();
    ctx.moveTo(a - r, b - r); ctx.lineTo(a + r, b + r); ctx.moveTo(a + r, b - r); ctx.lineTo(a - r, b + r); ctx.stroke();
  }

  function rover([x, y, heading], scale) {
    // Heading is clockwise from +y; the canvas turns clockwise too (its y points down).
    const [a, b] = toPx(x, y);
    const L = footprint[0] * scale, Wd = footprint[1] * scale;
    ctx.save(); ctx.translate(a, b); ctx.rotate(heading * Math.PI / 180);
    ctx.fillStyle = "rgba(255, 214, 10, 0.55)"; ctx.strokeStyle = "#ffd60a"; ctx.lineWidth = 2;
    ctx.fillRect(-Wd / 2, -L / 2, Wd, L); ctx.strokeRect(-Wd / 2, -L / 2, Wd, L);
    ctx.strokeStyle = "#000"; ctx.beginPath(); ctx.moveTo(0, 0); ctx.lineTo(0, -L * 0.9); ctx.stroke();
    ctx.fillStyle = "#000"; ctx.beginPath(); ctx.moveTo(-Wd * 0.2, -L * 0.7); ctx.lineTo(Wd * 0.2, -L * 0.7);
    ctx.lineTo(0, -L * 1.0); ctx.closePath(); ctx.fill();
    ctx.restore();
  }

  function scaleBar(scale, W, H) {
    const metres = niceStep(W / 5 / scale), px = metres * scale, m = W / 40;
    ctx.fillStyle = "rgba(0,0,0,0.55)"; ctx.fillRect(m - 6, H - m - 28, px + 12 + 60, 34);
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 3; ctx.beginPath();
    ctx.moveTo(m, H - m - 6); ctx.lineTo(m, H - m); ctx.lineTo(m + px, H - m); ctx.lineTo(m + px, H - m - 6); ctx.stroke();
    ctx.fillStyle = "#fff"; ctx.font = "14px system-ui";
    ctx.fillText(metres >= 1 ? `${metres} m` : `${Math.round(metres * 100)} cm`, m + px + 8, H - m);
  }

  canvas.addEventListener("click", (ev) => {
    if (!toWorld || readOnly || ended) return;
    const rect = canvas.getBoundingClientRect();
    const k = canvas.width / rect.width;
    const [x, y] = toWorld((ev.clientX - rect.left) * k, (ev.clientY - rect.top) * k);
    pending = [Math.round(x * 100) / 100, Math.round(y * 100) / 100];
    $("wx").value = pending[0].toFixed(2); $("wy").value = pending[1].toFixed(2);
    $("reply").textContent = `point (${pending[0].toFixed(2)}, ${pending[1].toFixed(2)}): add it or move a waypoint there`;
    $("reply").className = "";
    drawMap();
  });

  // ---------------------------------------------------------------- controls
  const number = (id) => { const v = $(id).value.trim(); return v === "" ? null : Number(v); };
  $("stop").addEventListener("click", () => send("stop"));
  $("home").addEventListener("click", () => send("home"));
  $("pause").addEventListener("click", () => send(state.flags && state.flags.paused ? "resume" : "pause"));
  // What the waypoint asks for on arrival, when any of it is filled in (a move without it keeps its own).
  const asks = () => {
    const heading = number("wheading"), wait = number("wwait"), action = $("waction").value;
    return heading === null && wait === null && !action ? {} : { heading, wait, action: action || [] };
  };
  $("route-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    send("add", { x: number("wx"), y: number("wy"), ...asks() }); pending = null;
  });
  $("move").addEventListener("click", () => {
    send("move", { index: Number($("which").value), x: number("wx"), y: number("wy"), ...asks() }); pending = null;
  });
  $("delete").addEventListener("click", () => send("delete", { index: Number($("which").value) }));
  window.addEventListener("resize", requestDraw);
  connect();
})();
