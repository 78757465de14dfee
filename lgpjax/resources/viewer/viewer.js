// The lgpjax evaluation viewer: plain JavaScript + SVG, no library, no network.
// Reads the runs embedded by lgpjax.eval.viewer (element #lgpjax-data) and draws
// the table of runs and, for a chosen run, its segment's runs side by side.
(function () {
  "use strict";
  var SVG_NS = "http://www.w3.org/2000/svg";
  var DEFAULT_DT = 0.1; // planner step (s) of records that do not say: 10 Hz
  var MODE_COLORS = { single: "#2ca02c", dynamic: "#1f77b4" };
  var OTHER_COLORS = ["#ff7f0e", "#9467bd", "#8c564b", "#bcbd22", "#17becf"];
  var OBJECT_COLORS = { red: "#e41a1c", green: "#2e9e3e", blue: "#2f5fd0", pink: "#ff69b4" };

  var data = JSON.parse(document.getElementById("lgpjax-data").textContent);
  var runs = data.runs;
  var modes = [];
  runs.forEach(function (r) { if (modes.indexOf(r.mode) < 0) modes.push(r.mode); });
  var bySegment = {};
  runs.forEach(function (r) { (bySegment[r.segment_id] = bySegment[r.segment_id] || []).push(r); });

  var state = { sortKey: null, sortDir: 1, selected: null, shown: [], step: 0, maxStep: 0, playing: false,
                timer: null, panels: [] };

  function $(id) { return document.getElementById(id); }
  function el(tag, attrs, text) {
    var node = document.createElement(tag);
    if (attrs) Object.keys(attrs).forEach(function (k) { node.setAttribute(k, attrs[k]); });
    if (text !== undefined && text !== null) node.textContent = String(text);
    return node;
  }
  function svg(tag, attrs, parent) {
    var node = document.createElementNS(SVG_NS, tag);
    if (attrs) Object.keys(attrs).forEach(function (k) { node.setAttribute(k, attrs[k]); });
    if (parent) parent.appendChild(node);
    return node;
  }
  function modeColor(mode) {
    if (MODE_COLORS[mode]) return MODE_COLORS[mode];
    var others = modes.filter(function (m) { return !MODE_COLORS[m]; });
    return OTHER_COLORS[Math.max(0, others.indexOf(mode)) % OTHER_COLORS.length];
  }
  function fmt(v, digits) {
    if (v === null || v === undefined) return "\u2013";
    if (typeof v === "number") return digits === undefined ? String(v) : v.toFixed(digits);
    return String(v);
  }

  // ------------------------------------------------------------------ the table

  var COLUMNS = [
    { key: "segment", label: "segment", text: true, get: function (r) { return r.segment; } },
    { key: "mode", label: "mode", text: true, get: function (r) { return r.mode; } },
    { key: "success", label: "success", text: true, get: function (r) { return r.success ? "yes" : "no"; } },
    { key: "kind", label: "failure kind", text: true, get: function (r) { return r.metrics.failure_kind; } },
    { key: "clear", label: "min clearance to human (m)", digits: 3, get: function (r) { return r.metrics.min_clearance_human; } },
    { key: "near", label: "steps < " + data.near_human_m + " m", get: function (r) { return r.metrics.steps_near_human; } },
    { key: "col", label: "collisions", get: function (r) { return r.metrics.collisions; } },
    { key: "replans", label: "replans", get: function (r) { return r.metrics.replans; } },
    { key: "ttr", label: "task time reduction", digits: 3, get: function (r) { return r.metrics.task_time_reduction; } },
    { key: "path", label: "path length (m)", digits: 2, get: function (r) { return r.metrics.path_length; } },
    { key: "steps", label: "completion steps", get: function (r) { return r.metrics.completion_steps; } },
    { key: "reason", label: "failure reason", text: true, cls: "reason", get: function (r) { return r.failure_reason || ""; } }
  ];

  function buildHead() {
    var head = $("runs-head");
    COLUMNS.forEach(function (c) {
      var th = el("th", { "data-key": c.key, "class": c.text ? "text" : "" }, c.label);
      th.addEventListener("click", function () {
        state.sortDir = state.sortKey === c.key ? -state.sortDir : 1;
        state.sortKey = c.key;
        renderTable();
      });
      head.appendChild(th);
    });
  }

  function buildFilters() {
    var modeSel = $("filter-mode"), kindSel = $("filter-kind");
    modes.forEach(function (m) { modeSel.appendChild(el("option", { value: m }, m)); });
    var kinds = [];
    runs.forEach(function (r) { var k = r.metrics.failure_kind; if (k !== "none" && kinds.indexOf(k) < 0) kinds.push(k); });
    kinds.sort().forEach(function (k) { kindSel.appendChild(el("option", { value: k }, k)); });
    ["filter-mode", "filter-outcome", "filter-kind"].forEach(function (id) { $(id).addEventListener("change", renderTable); });
    $("filter-text").addEventListener("input", renderTable);
    $("quick-failed-dynamic").hidden = modes.indexOf("dynamic") < 0;
    $("quick-failed-dynamic").addEventListener("click", function () { setFilters("dynamic", "failed", "", ""); });
    $("quick-all").addEventListener("click", function () { setFilters("", "", "", ""); });
  }

  function setFilters(mode, outcome, kind, text) {
    $("filter-mode").value = mode; $("filter-outcome").value = outcome;
    $("filter-kind").value = kind; $("filter-text").value = text;
    renderTable();
  }

  function visibleRuns() {
    var mode = $("filter-mode").value, outcome = $("filter-outcome").value, kind = $("filter-kind").value;
    var text = $("filter-text").value.trim().toLowerCase();
    var out = runs.filter(function (r) {
      if (mode && r.mode !== mode) return false;
      if (outcome === "success" && !r.success) return false;
      if (outcome === "failed" && r.success) return false;
      if (kind && r.metrics.failure_kind !== kind) return false;
      if (text && (r.segment + " " + r.task + " " + (r.failure_reason || "")).toLowerCase().indexOf(text) < 0) return false;
      return true;
    });
    if (state.sortKey) {
      var col = COLUMNS.filter(function (c) { return c.key === state.sortKey; })[0];
      out.sort(function (a, b) {
        var x = col.get(a), y = col.get(b);
        if (x === null || x === undefined) return 1;
        if (y === null || y === undefined) return -1;
        var c = col.text ? String(x).localeCompare(String(y)) : x - y;
        return (c || a.id - b.id) * state.sortDir;
      });
    }
    return out;
  }

  function renderTable() {
    var body = $("runs-body");
    while (body.firstChild) body.removeChild(body.firstChild);
    var shown = visibleRuns();
    var mates = state.selected === null ? [] : bySegment[runs[state.selected].segment_id].map(function (r) { return r.id; });
    shown.forEach(function (r) {
      var tr = el("tr", { "data-run": r.id });
      if (r.id === state.selected) tr.className = "selected";
      else if (mates.indexOf(r.id) >= 0) tr.className = "segment-mate";
      COLUMNS.forEach(function (c) {
        var v = c.get(r);
        var cls = (c.text ? "text " : "") + (c.cls || "");
        if (c.key === "success") cls += r.success ? " ok" : " failed";
        var td = el("td", { "class": cls.trim() }, c.digits !== undefined ? fmt(v, c.digits) : fmt(v));
        if (c.key === "reason" && v) td.title = v;
        tr.appendChild(td);
      });
      tr.addEventListener("click", function () { select(r.id); });
      body.appendChild(tr);
    });
    Array.prototype.forEach.call($("runs-head").children, function (th) {
      th.classList.remove("sorted-asc", "sorted-desc");
      if (th.getAttribute("data-key") === state.sortKey) th.classList.add(state.sortDir > 0 ? "sorted-asc" : "sorted-desc");
    });
    $("row-count").textContent = shown.length + " of " + runs.length + " runs";
  }

  function overview() {
    var parts = modes.map(function (m) {
      var of = runs.filter(function (r) { return r.mode === m; });
      var ok = of.filter(function (r) { return r.success; }).length;
      return m + ": " + ok + " / " + of.length + " succeeded";
    });
    var segments = Object.keys(bySegment).length;
    $("overview").textContent = runs.length + " runs of " + segments + " segments; " + parts.join("; ") +
      ". Choose a run to see it from above beside the other modes' runs of its segment.";
  }

  // ------------------------------------------------------------------ one run's top view

  function bounds(shown) {
    // one frame for all runs shown side by side: every scene, robot and human path
    var xs = [], ys = [];
    function add(x, y, r) { xs.push(x - r, x + r); ys.push(y - r, y + r); }
    shown.forEach(function (run) {
      var scene = data.scenes[run.scene];
      scene.obstacles.forEach(function (o) { add(o.center[0], o.center[1], o.radius || 0); });
      scene.locations.forEach(function (l) { add(l.center[0], l.center[1], Math.max(l.limit_radius || 0, l.area_radius || 0)); });
      run.robot.forEach(function (p) { if (p) add(p[0], p[1], 0.2); });
      data.human_paths[run.human].forEach(function (p) { if (p) add(p[0], p[1], 0.3); });
    });
    if (!xs.length) { xs = [-1, 1]; ys = [-1, 1]; }
    var pad = 0.15;
    return { x0: Math.min.apply(null, xs) - pad, x1: Math.max.apply(null, xs) + pad,
             y0: Math.min.apply(null, ys) - pad, y1: Math.max.apply(null, ys) + pad };
  }

  function pointsAttr(points, from, to) {
    var out = [];
    for (var i = Math.max(0, from); i < Math.min(points.length, to); i++) {
      var p = points[i];
      if (p) out.push(p[0] + "," + p[1]);
    }
    return out.join(" ");
  }

  function objectStyle(name) {
    var color = "#555";
    Object.keys(OBJECT_COLORS).forEach(function (k) { if (name.indexOf(k) >= 0) color = OBJECT_COLORS[k]; });
    var shape = name.indexOf("cup") === 0 ? "circle" : name.indexOf("plate") === 0 ? "square" : "diamond";
    return { color: color, shape: shape };
  }

  function objectAt(points, step) {
    var at = null;
    for (var i = 0; i < points.length; i++) { if (points[i][0] <= step) at = points[i]; else break; }
    return at;
  }

  function runningPlan(run, step) {
    // the latest trajectory known at `step`: a taken plan or a recorded re-solve
    var best = null;
    run.plans.forEach(function (p) { if (p.step <= step && p.x.length && (!best || p.step >= best.step)) best = { step: p.step, x: p.x, plan: p }; });
    run.planning.forEach(function (e) {
      if (e.x && e.feasible && e.step <= step && (!best || e.step > best.step)) best = { step: e.step, x: e.x, plan: null };
    });
    return best;
  }

  function currentPlanInfo(run, step) {
    var p = null;
    run.plans.forEach(function (q) { if (q.step <= step) p = q; });
    return p;
  }

  function makePanel(run, b) {
    var scene = data.scenes[run.scene];
    var human = data.human_paths[run.human];
    var color = modeColor(run.mode);
    var panel = el("div", { "class": "panel" + (run.id === state.selected ? " selected" : ""), "data-run": run.id });
    panel.appendChild(el("h2", null, run.segment + " \u2014 " + run.mode + (run.success ? " (success)" : " (failed)")));
    var m = run.metrics;
    panel.appendChild(el("p", { "class": "status" },
      (run.success ? "success" : "failed: " + (run.failure_reason || m.failure_kind)) +
      "; min clearance to human " + fmt(m.min_clearance_human, 3) + " m, " + fmt(m.steps_near_human) +
      " steps < " + data.near_human_m + " m; human collision steps during / after the robot's task " +
      fmt(m.human_collision_steps_during) + " / " + fmt(m.human_collision_steps_after) + "; replans " +
      fmt(m.replans) + "; path " + fmt(m.path_length, 2) + " m"));
    var room = svg("svg", { "class": "room", viewBox: [b.x0, -b.y1, b.x1 - b.x0, b.y1 - b.y0].join(" "),
                            "data-run": run.id, role: "img" });
    room.style.aspectRatio = ((b.x1 - b.x0) / (b.y1 - b.y0)).toFixed(4);
    panel.appendChild(room);
    var world = svg("g", { transform: "scale(1,-1)" }, room);
    var labels = svg("g", null, room);
    scene.locations.forEach(function (l) {
      if (l.area_radius) svg("circle", { "class": "area", cx: l.center[0], cy: l.center[1], r: l.area_radius }, world);
      if (l.limit_radius) svg("circle", { "class": "limit", cx: l.center[0], cy: l.center[1], r: l.limit_radius }, world);
    });
    scene.obstacles.forEach(function (o) {
      var c = svg("circle", { "class": "disc obstacle", cx: o.center[0], cy: o.center[1], r: o.radius }, world);
      svg("title", null, c).textContent = o.name || "obstacle";
    });
    scene.locations.forEach(function (l) {
      svg("text", { "class": "label", x: l.center[0], y: -l.center[1] }, labels).textContent = l.name;
    });
    svg("polyline", { "class": "human-path", points: pointsAttr(human, 0, human.length) }, world);
    if (run.predicted) svg("polyline", { "class": "predicted-path", points: pointsAttr(run.predicted, 0, run.predicted.length) }, world);
    svg("polyline", { "class": "robot-path-all", stroke: color, points: pointsAttr(run.robot, 0, run.robot.length) }, world);
    var trail = svg("polyline", { "class": "robot-trail", stroke: color, points: "" }, world);
    var plan = svg("polyline", { "class": "plan", points: "" }, world);
    run.collisions.forEach(function (c) {
      var p = run.robot[Math.min(c.step, run.robot.length - 1)];
      if (!p) return;
      var d = 0.09;
      var g = svg("g", { "class": "collision-mark" }, world);
      svg("line", { x1: p[0] - d, y1: p[1] - d, x2: p[0] + d, y2: p[1] + d }, g);
      svg("line", { x1: p[0] - d, y1: p[1] + d, x2: p[0] + d, y2: p[1] - d }, g);
      svg("title", null, g).textContent = "collision with " + c.name + " at step " + c.step;
    });
    var objects = {};
    Object.keys(run.objects).forEach(function (name) {
      var st = objectStyle(name), s = 0.055, node;
      if (st.shape === "circle") node = svg("circle", { r: s }, world);
      else if (st.shape === "square") node = svg("rect", { x: -s, y: -s, width: 2 * s, height: 2 * s }, world);
      else node = svg("polygon", { points: [0, s * 1.3, s * 1.3, 0, 0, -s * 1.3, -s * 1.3, 0].join(",") }, world);
      node.setAttribute("class", "object");
      node.setAttribute("fill", st.color);
      node.setAttribute("data-object", name);
      svg("title", null, node).textContent = name;
      objects[name] = node;
    });
    var humanDisc = human.length ? svg("circle", { "class": "disc human", r: scene.human_radius, cx: 0, cy: 0 }, world) : null;
    var robotDisc = svg("circle", { "class": "disc robot", fill: color, r: scene.robot_radius, cx: 0, cy: 0,
                                    "data-run": run.id }, world);
    var now = el("p", { "class": "now" });
    var timeline = makeTimeline(run);
    panel.appendChild(timeline);
    panel.appendChild(now);
    return { run: run, node: panel, room: room, trail: trail, plan: plan, objects: objects, human: humanDisc,
             robot: robotDisc, now: now, timeline: timeline, cursor: timeline.querySelector(".cursor") };
  }

  function makeTimeline(run) {
    var n = Math.max(state.maxStep, 1);
    var t = svg("svg", { "class": "timeline", viewBox: "-8 0 1016 34", preserveAspectRatio: "none", "data-run": run.id });
    function x(step) { return (1000 * step / n).toFixed(2); }
    function tip(node, text) { svg("title", null, node).textContent = text; }
    var last = run.robot.length - 1;
    svg("rect", { x: 0, y: 0, width: x(last), height: 34, fill: "#eaeaea" }, t);
    if (run.human_end_step !== null && run.human_end_step !== undefined) {
      tip(svg("line", { "class": "human-end", x1: x(run.human_end_step), x2: x(run.human_end_step), y1: 0, y2: 34 }, t),
          "the human's part ends (step " + run.human_end_step + ")");
    }
    if (run.robot_done_step !== null && run.robot_done_step !== undefined) {
      tip(svg("line", { "class": "done", x1: x(run.robot_done_step), x2: x(run.robot_done_step), y1: 0, y2: 34 }, t),
          "the robot's plan ends (step " + run.robot_done_step + ")");
    }
    run.planning.forEach(function (e) {
      if (e.kind !== "search") {  // a re-solve of the running skeleton, or another single NLP of the moment
        var what = e.kind === "reopt" ? "re-solve of the running skeleton" : e.kind + " NLP";
        tip(svg("line", { "class": e.feasible ? "reopt" : "reopt-bad", x1: x(e.step), x2: x(e.step), y1: 1, y2: 9 }, t),
            "step " + e.step + ": " + what + " (" + (e.feasible ? "feasible" : "infeasible") + ")");
      } else {
        var cx = +x(e.step);
        tip(svg("polygon", { "class": e.feasible ? "search" : "search-failed",
                             points: [cx - 5, 21, cx + 5, 21, cx, 11].join(",") }, t),
            "step " + e.step + ": search, " + fmt(e.nlps) + " NLPs solved, " + (e.feasible ? "plan taken" : "no feasible skeleton"));
      }
    });
    run.collisions.forEach(function (c) {
      tip(svg("rect", { "class": "col", x: x(c.step), y: 23, width: 3, height: 10 }, t),
          "step " + c.step + ": collision with " + c.name + " (clearance " + fmt(c.clearance, 3) + " m)");
    });
    run.events.forEach(function (e) {
      tip(svg("circle", { "class": e.done ? "event" : "event-refused", cx: x(e.step), cy: 28, r: 2.2 }, t),
          "step " + e.step + ": " + e.action + (e.done ? "" : " refused: " + e.why));
    });
    svg("line", { "class": "cursor", x1: 0, x2: 0, y1: 0, y2: 34 }, t);
    t.addEventListener("click", function (ev) {
      var box = t.getBoundingClientRect();
      var vx = -8 + (ev.clientX - box.left) / box.width * 1016;  // the viewBox's x
      setStep(Math.round(vx / 1000 * n));
    });
    return t;
  }

  function drawPanel(p, step) {
    var run = p.run, human = data.human_paths[run.human];
    var k = Math.min(step, run.robot.length - 1);
    var r = run.robot[k];
    if (r) { p.robot.setAttribute("cx", r[0]); p.robot.setAttribute("cy", r[1]); }
    p.robot.setAttribute("data-step", k);
    p.trail.setAttribute("points", pointsAttr(run.robot, 0, k + 1));
    if (p.human) {
      var h = step < human.length ? human[step] : null;
      if (h) { p.human.setAttribute("cx", h[0]); p.human.setAttribute("cy", h[1]); p.human.removeAttribute("visibility"); }
      else p.human.setAttribute("visibility", "hidden");
    }
    Object.keys(p.objects).forEach(function (name) {
      var at = objectAt(run.objects[name], k), node = p.objects[name];
      if (!at) { node.setAttribute("visibility", "hidden"); return; }
      node.removeAttribute("visibility");
      node.setAttribute("transform", "translate(" + at[1] + "," + at[2] + ")");
    });
    var running = runningPlan(run, k);
    var finished = step >= run.robot.length - 1;
    if (running && !finished) {
      p.plan.setAttribute("points", pointsAttr(running.x, k - running.step, running.x.length));
    } else p.plan.setAttribute("points", "");
    var info = currentPlanInfo(run, k);
    var text = finished ? "run over at step " + (run.robot.length - 1) + ". " : "";
    if (info) {
      text += "plan taken at step " + info.step + " (rank " + fmt(info.rank) + ", cost " + fmt(info.cost, 2) + "): " +
        info.skeleton.length + " actions: " + info.skeleton.slice(0, 4).join(", ") + (info.skeleton.length > 4 ? ", ..." : "");
    } else text += "no plan yet";
    var hits = run.collisions.filter(function (c) { return c.step === k; });
    if (hits.length) text += " \u2014 COLLISION with " + hits.map(function (c) { return c.name; }).join(", ");
    p.now.textContent = text;
    p.cursor.setAttribute("x1", (1000 * step / Math.max(state.maxStep, 1)).toFixed(2));
    p.cursor.setAttribute("x2", (1000 * step / Math.max(state.maxStep, 1)).toFixed(2));
  }

  // ------------------------------------------------------------------ selection and time

  function select(id) {
    stop();
    state.selected = id;
    var run = runs[id];
    var mates = bySegment[run.segment_id].slice().sort(function (a, b) {
      return modes.indexOf(a.mode) - modes.indexOf(b.mode) || a.id - b.id;
    });
    state.shown = mates;
    state.maxStep = Math.max.apply(null, mates.map(function (r) { return Math.max(r.robot.length - 1, 0); }));
    var box = $("panels");
    while (box.firstChild) box.removeChild(box.firstChild);
    var frame = bounds(mates);
    state.panels = mates.map(function (r) { return makePanel(r, frame); });
    state.panels.forEach(function (p) { box.appendChild(p.node); });
    $("slider").max = state.maxStep;
    $("detail").hidden = false;
    setStep(0);
    renderTable();
    if (window.location.protocol !== "about:") {
      try { history.replaceState(null, "", "#run=" + id); } catch (e) { /* file:// may refuse: the hash is optional */ }
    }
  }

  function setStep(step) {
    step = Math.max(0, Math.min(state.maxStep, Math.round(step)));
    state.step = step;
    $("slider").value = step;
    $("clock").textContent = "t = " + (step * stepSeconds()).toFixed(1) + " s (step " + step + " of " + state.maxStep + ")";
    state.panels.forEach(function (p) { drawPanel(p, step); });
  }

  function stepSeconds() {
    return state.shown.length && state.shown[0].dt > 0 ? state.shown[0].dt : DEFAULT_DT;
  }

  function play() {
    if (state.playing || state.selected === null) return;
    if (state.step >= state.maxStep) setStep(0);
    state.playing = true;
    $("play").textContent = "pause";
    var stepsPerTick = 1, interval = 1000 * stepSeconds() / +$("speed").value;
    if (interval < 20) { stepsPerTick = Math.round(20 / interval); interval = 20; }
    state.timer = window.setInterval(function () {
      if (state.step >= state.maxStep) { stop(); return; }
      setStep(state.step + stepsPerTick);
    }, interval);
  }

  function stop() {
    if (state.timer !== null) window.clearInterval(state.timer);
    state.timer = null;
    state.playing = false;
    $("play").textContent = "play";
  }

  function init() {
    $("title").textContent = data.title || "lgpjax evaluation";
    overview();
    buildHead();
    buildFilters();
    renderTable();
    $("slider").addEventListener("input", function () { stop(); setStep(+$("slider").value); });
    $("play").addEventListener("click", function () { if (state.playing) stop(); else play(); });
    $("speed").addEventListener("change", function () { if (state.playing) { stop(); play(); } });
    document.addEventListener("keydown", function (ev) {
      var tag = ev.target.tagName;
      if (state.selected === null || tag === "BUTTON" || tag === "SELECT" ||
          tag === "INPUT" && ev.target.type !== "range") return;  // their own keys
      if (ev.key === " ") { ev.preventDefault(); if (state.playing) stop(); else play(); }
      else if (ev.key === "ArrowRight" && ev.target.type !== "range") { stop(); setStep(state.step + 1); }
      else if (ev.key === "ArrowLeft" && ev.target.type !== "range") { stop(); setStep(state.step - 1); }
    });
    var m = /run=(\d+)/.exec(window.location.hash);
    if (m && runs[+m[1]]) select(+m[1]);
    window.lgpjaxViewer = {
      ready: true, runs: runs.length, select: select, setStep: setStep,
      step: function () { return state.step; },
      shown: function () { return state.shown.map(function (r) { return r.id; }); }
    };
    document.body.setAttribute("data-ready", "true");
  }

  init();
})();
