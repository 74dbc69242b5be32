// forestnav live dashboard: draws the map on a canvas and shows the run's state; no build step.
"use strict";
(function () {
  const params = new URLSearchParams(location.search);
  const token = params.get("token");
  const wsUrl = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" +
    (token ? "?token=" + encodeURIComponent(token) : "");
  const canvas = document.getElementById("map");
  const ctx = canvas.getContext("2d");
  const $ = (id) => document.getElementById(id);
  let mission = null, state = null, trail = [], ws = null, view = null;
  // exposed for tests and for the curious: the last state, how many arrived, and when
  window.forestnav = { state: null, mission: null, messages: 0, lastMessageAt: 0,
    send: (m) => ws && ws.send(JSON.stringify(m)) };
  const AGES = ["gnss", "heading", "obstacles", "people"];
  const STARTABLE = ["ready", "paused"];  // the states in which the loop takes START; PAUSE only when running

  function fit() {
    canvas.width = canvas.clientWidth * devicePixelRatio;
    canvas.height = canvas.clientHeight * devicePixelRatio;
    if (!mission) return;
    const xs = [], ys = [];
    if (mission.start) { xs.push(mission.start.x_m); ys.push(mission.start.y_m); }
    if (state) { xs.push(state.x_m); ys.push(state.y_m); }  // no start on the machine: where it is
    for (const [x, y] of mission.waypoints) { xs.push(x); ys.push(y); }
    for (const ob of mission.obstacles) for (const [x, y] of ob) { xs.push(x); ys.push(y); }
    for (const p of mission.people_paths) for (const [x, y] of p) { xs.push(x); ys.push(y); }
    const margin = 4;
    const x0 = Math.min(...xs) - margin, x1 = Math.max(...xs) + margin;
    const y0 = Math.min(...ys) - margin, y1 = Math.max(...ys) + margin;
    const s = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
    view = { s, ox: (canvas.width - s * (x1 - x0)) / 2 - s * x0, oy: (canvas.height + s * (y1 - y0)) / 2 + s * y0 };
  }
  const px = (x) => view.ox + view.s * x;
  const py = (y) => view.oy - view.s * y;  // y north is up

  function poly(points, close) {
    ctx.beginPath();
    points.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    if (close) ctx.closePath();
  }

  function draw() {
    requestAnimationFrame(draw);
    if (!mission || !view) return;
    const lw = devicePixelRatio;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#8b5a2b"; ctx.strokeStyle = "#000"; ctx.lineWidth = lw;
    for (const ob of mission.obstacles) { poly(ob, true); ctx.fill(); ctx.stroke(); }
    ctx.setLineDash([8 * lw, 6 * lw]); ctx.strokeStyle = "#9aa59f"; ctx.lineWidth = 1.5 * lw;
    for (const [x0, y0, x1, y1] of mission.segments) { poly([[x0, y0], [x1, y1]], false); ctx.stroke(); }
    ctx.setLineDash([]);
    ctx.strokeStyle = "rgba(255,120,120,0.5)";
    for (const p of mission.people_paths) { poly(p, false); ctx.stroke(); }
    mission.waypoints.forEach(([x, y], i) => {
      ctx.fillStyle = state && state.goal_index === i ? "#ffeb3b" : "#4caf50";
      ctx.beginPath(); ctx.arc(px(x), py(y), 6 * lw, 0, 2 * Math.PI); ctx.fill();
      ctx.fillStyle = "#e8ece9"; ctx.font = `${12 * lw}px sans-serif`; ctx.fillText(String(i), px(x) + 8 * lw, py(y) - 8 * lw);
    });
    if (!state) return;
    if (state.path && state.path.length > 1) {
      ctx.strokeStyle = "#b388ff"; ctx.lineWidth = 2 * lw; poly(state.path, false); ctx.stroke();
    }
    if (trail.length > 1) { ctx.strokeStyle = "#42a5f5"; ctx.lineWidth = 2 * lw; poly(trail, false); ctx.stroke(); }
    if (state.goal_xy) {
      ctx.strokeStyle = "#ffeb3b"; ctx.lineWidth = 2 * lw;
      ctx.beginPath(); ctx.arc(px(state.goal_xy[0]), py(state.goal_xy[1]), 12 * lw, 0, 2 * Math.PI); ctx.stroke();
    }
    for (const [x, y] of state.people || []) {
      ctx.fillStyle = "#ff5252"; ctx.beginPath(); ctx.arc(px(x), py(y), 7 * lw, 0, 2 * Math.PI); ctx.fill();
    }
    // the tractor: its footprint, rotated, with a nose mark
    const { x_m: x, y_m: y, yaw_rad: yaw } = state, hl = mission.length_m / 2, hw = mission.width_m / 2;
    const c = Math.cos(yaw), s = Math.sin(yaw);
    const corner = (a, b) => [x + a * c - b * s, y + a * s + b * c];
    ctx.fillStyle = state.action === "stop" ? "#ef5350" : "#ffa726"; ctx.strokeStyle = "#000";
    poly([corner(hl, hw), corner(-hl, hw), corner(-hl, -hw), corner(hl, -hw)], true); ctx.fill(); ctx.stroke();
    ctx.fillStyle = "#000"; poly([corner(hl, 0.35 * hw), corner(hl, -0.35 * hw), corner(hl + 0.4, 0)], true); ctx.fill();
  }

  function show(st) {
    const f = (v, d) => (v === null || v === undefined ? "–" : v.toFixed(d));
    const run = st.run_state;
    for (const row of document.querySelectorAll("tr.runtime")) row.hidden = run === null || run === undefined;
    if (run) { $("runstate").textContent = run; $("runreason").textContent = st.run_reason || "–"; }
    $("start").disabled = !!run && !STARTABLE.includes(run);
    $("pause").disabled = !!run && run !== "running";
    $("t").textContent = f(st.t_s, 1) + " s";
    $("v").textContent = f(st.v_mps, 2) + " m/s";
    $("w").textContent = f(st.w_radps, 2) + " rad/s";
    $("cmd").textContent = f(st.v_cmd_mps, 2) + " / " + f(st.w_cmd_radps, 2);
    $("cte").textContent = st.tracking && st.cte_m !== null ? f(100 * st.cte_m, 1) + " cm" : "–";
    $("fix").textContent = st.fix_mode;
    $("goal").textContent = `${Math.min(st.goal_index + 1, st.goals_total)} / ${st.goals_total}`;
    $("phase").textContent = st.phase;
    const act = $("action");
    act.textContent = st.action + (st.reason ? ` (${st.reason})` : "");
    act.className = "v " + st.action;
    const es = $("estopstate");
    es.textContent = st.estop_pressed ? "PRESSED" : (st.estop_latched ? "latched — reset" : "clear");
    es.className = "v " + (st.estop_pressed || st.estop_latched ? "stop" : "go");
    const limits = (mission && mission.age_limits_s) || {};
    for (const k of AGES) {  // red: never heard, or older than the supervisor's limit (which then holds the machine)
      const age = st.ages_s ? st.ages_s[k] : null, limit = limits[k], cell = $("age-" + k);
      const never = age === null || age === undefined;
      cell.textContent = never ? "never" : f(age, 2) + " s";
      cell.classList.toggle("stale", never || (typeof limit === "number" && age > limit));
    }
    const person = $("person");
    person.classList.toggle("alert", !!st.person_alert);
    person.textContent = st.person_alert ? `PERSON ${f(st.person_m, 1)} m` :
      (st.person_m !== null ? `person at ${f(st.person_m, 1)} m` : "no person");
    const held = st.estop_pressed ? "E-STOP pressed — reset to go on" :
      (st.estop_latched ? "E-STOP latched — reset to go on" : "live");
    $("status").textContent = st.finished ? (st.finished.completed ? "mission completed" : "run ended") : held;
  }

  function connect() {
    ws = new WebSocket(wsUrl);
    ws.onopen = () => { $("status").textContent = "connected"; };
    ws.onclose = () => { $("status").textContent = "disconnected — retrying"; setTimeout(connect, 1000); };
    ws.onmessage = (ev) => {
      const msg = JSON.parse(ev.data);
      if (msg.type === "hello") {
        mission = msg.mission; trail = []; $("title").textContent = "forestnav — " + mission.scenario;
        window.forestnav.mission = mission;
        $("controls").hidden = !mission.controls;
        $("tlabel").textContent = mission.simulated === false ? "time" : "sim time";
        fit();
      } else if (msg.type === "state") {
        const first = state === null;
        state = msg;
        if (first && mission && !mission.start) fit();  // frame the machine where it is
        const last = trail[trail.length - 1];
        if (!last || Math.hypot(last[0] - msg.x_m, last[1] - msg.y_m) > 0.05) trail.push([msg.x_m, msg.y_m]);
        if (trail.length > 20000) trail.splice(0, trail.length - 20000);
        window.forestnav.state = msg;
        window.forestnav.messages += 1;
        window.forestnav.lastMessageAt = performance.now();
        show(msg);
      }
    };
  }

  $("estop").addEventListener("click", () => window.forestnav.send({ type: "estop" }));
  $("reset").addEventListener("click", () => window.forestnav.send({ type: "reset" }));
  $("start").addEventListener("click", () => window.forestnav.send({ type: "start" }));
  $("pause").addEventListener("click", () => window.forestnav.send({ type: "pause" }));
  addEventListener("resize", fit);
  connect();
  requestAnimationFrame(draw);
})();
