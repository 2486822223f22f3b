// rearrange plan viewer: plays a rearrange-viewer/1 data block (embedded in this page) step by
// step. No dependencies, no network. DOM hooks for tests and scripts are listed in docs/viewer.md.
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var D = JSON.parse(document.getElementById("plan-data").textContent);
  var N = D.actions.length;
  var M = D.objects.length;
  var BASE_MS = 900;          // one action at 1x speed
  var EMPTY_SHARE = 0.35;     // share of it for the tool's empty travel to the pick

  var root = document.getElementById("viewer");
  // Three stacked drawings, each its own compositing layer, so that a change repaints only the
  // layer it is in: under (frame, travelled legs, buffer poses), stage (goals, objects: the costly
  // one, changed by a single object per frame), over (the action in progress and the tool).
  var under = document.getElementById("stage-under");
  var svg = document.getElementById("stage");
  var over = document.getElementById("stage-over");
  var $ = function (id) { return document.getElementById(id); };

  function el(tag, attrs, parent) {
    var e = document.createElementNS(NS, tag);
    for (var k in attrs) { if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, attrs[k]); }
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v) {
    var a = Math.abs(v);
    var d = a >= 100 ? 1 : a >= 1 ? 2 : 4;
    return (+v.toFixed(d)).toString();
  }
  // Data attributes keep the page's full precision (its data is rounded to ~1e-5 of the workspace).
  function exact(v) { return String(+v.toPrecision(10)); }
  function fmtPose(p) { return "(" + fmt(p[0]) + ", " + fmt(p[1]) + ", " + fmt(p[2]) + ")"; }
  // Scene y points up, SVG y down: every point is drawn at (x, -y).
  function localPath(pts) {
    var s = "";
    for (var i = 0; i < pts.length; i++) s += (i ? "L" : "M") + pts[i][0] + " " + (-pts[i][1]);
    return s + "Z";
  }
  function worldPath(pts) { return localPath(pts); }
  function poseTransform(p) { return "translate(" + p[0] + " " + (-p[1]) + ") rotate(" + (-p[2]) + ")"; }

  // --- states: poses of every object after t actions (t = 0..N), by replaying the actions ---
  var states = new Float64Array((N + 1) * M * 3);
  for (var j = 0; j < M; j++) {
    for (var c = 0; c < 3; c++) states[j * 3 + c] = D.objects[j].start[c];
  }
  var moves = [];           // per object: the steps that move it
  for (j = 0; j < M; j++) moves.push([]);
  for (var t = 1; t <= N; t++) {
    states.copyWithin(t * M * 3, (t - 1) * M * 3, t * M * 3);
    var a = D.actions[t - 1];
    if (a.object >= 0) {
      for (c = 0; c < 3; c++) states[(t * M + a.object) * 3 + c] = a.place[c];
      moves[a.object].push(t);
    }
  }
  function poseAt(t, k) {
    var o = (t * M + k) * 3;
    return [states[o], states[o + 1], states[o + 2]];
  }

  // --- static drawing ---
  var ex = D.extent;
  [under, svg, over].forEach(function (layer) {
    layer.setAttribute("viewBox", [ex[0], -ex[3], ex[2] - ex[0], ex[3] - ex[1]].join(" "));
    layer.setAttribute("preserveAspectRatio", "xMidYMid meet");
  });
  var ws = D.workspace;
  el("rect", { "class": "frame", x: ws[0], y: -ws[3], width: ws[2] - ws[0], height: ws[3] - ws[1] }, under);
  var gObst = el("g", { id: "obstacles" }, under);
  D.obstacles.forEach(function (o) { el("path", { "class": "obstacle", d: worldPath(o) }, gObst); });
  var gRegions = el("g", { id: "regions" }, under);
  (D.buffer_zones || []).forEach(function (o) { el("path", { "class": "zone", d: worldPath(o) }, gRegions); });
  (D.keep_out || []).forEach(function (o) { el("path", { "class": "keepout", d: worldPath(o) }, gRegions); });
  var fs = D.label_size;
  var gGoals = el("g", { id: "goals" }, svg);
  var goalEls = D.objects.map(function (o, k) {
    var g = el("g", { "class": "goal-g", "data-id": String(o.id) }, gGoals);
    var p = el("path", { "class": "goal", d: localPath(o.local), transform: poseTransform(o.goal), stroke: o.color }, g);
    var moved = o.start[0] !== o.goal[0] || o.start[1] !== o.goal[1] || o.start[2] !== o.goal[2];
    if (moved) {
      var lc = centroid(o.local, o.goal);
      var tx = el("text", { "class": "goal-label", x: lc[0], y: -lc[1], "font-size": 0.85 * fs,
        "text-anchor": "middle", "dominant-baseline": "central", fill: o.color }, g);
      tx.textContent = String(o.id);
    }
    return p;
  });
  var gBuf = el("g", { id: "buffers" }, under);
  var gTrails = el("g", { id: "trails" }, under);
  var defs = el("defs", {}, over);
  // Arrow heads in scene units (strokes are in screen pixels, so strokeWidth units would vanish).
  var headSize = Math.max(0.022 * Math.max(ex[2] - ex[0], ex[3] - ex[1]), 0.6 * D.label_size);
  ["goal", "buffer"].forEach(function (kind) {
    var mk = el("marker", { id: "head-" + kind, viewBox: "0 0 10 10", refX: 9, refY: 5,
      markerWidth: headSize, markerHeight: headSize, orient: "auto-start-reverse",
      markerUnits: "userSpaceOnUse" }, defs);
    el("path", { d: "M0 0L10 5L0 10z", fill: kind === "goal" ? "#1b1b1b" : "#d1001f" }, mk);
  });
  var gCur = el("g", { id: "current" }, over);
  var ghost = el("path", { id: "ghost", d: "", visibility: "hidden" }, gCur);
  var curEmpty = el("line", { id: "cur-empty", "class": "trail", visibility: "hidden" }, gCur);
  var curMove = el("line", { id: "cur-move", "class": "trail", visibility: "hidden" }, gCur);
  var gObj = el("g", { id: "objects" }, svg);
  var objEls = D.objects.map(function (o, k) {
    var g = el("g", { "class": "obj", "data-id": String(o.id), "data-index": k }, gObj);
    var p = el("path", { d: localPath(o.local), fill: o.color, "fill-opacity": 0.8,
      stroke: darker(o.color) }, g);
    var tx = el("text", { "font-size": fs, "text-anchor": "middle", "dominant-baseline": "central" }, g);
    tx.textContent = String(o.id);
    return { g: g, path: p, text: tx, drawn: null };
  });
  if (D.home) {
    var h = D.home, s = 0.012 * Math.max(ex[2] - ex[0], ex[3] - ex[1]);
    el("rect", { id: "home", x: h[0] - s / 2, y: -h[1] - s / 2, width: s, height: s }, under);
  }
  var toolR = 0.008 * Math.max(ex[2] - ex[0], ex[3] - ex[1]);
  var tool = el("circle", { id: "tool", r: toolR, cx: 0, cy: 0, visibility: "hidden" }, over);

  function darker(hex) {
    var v = parseInt(hex.slice(1), 16);
    var r = Math.round(((v >> 16) & 255) * 0.7), g = Math.round(((v >> 8) & 255) * 0.7), b = Math.round((v & 255) * 0.7);
    return "rgb(" + r + "," + g + "," + b + ")";
  }
  function centroid(local, p) {
    // Area centroid of the outline, placed at pose p (labels sit on the area, not the origin).
    var A = 0, cx = 0, cy = 0, n = local.length;
    for (var i = 0; i < n; i++) {
      var x0 = local[i][0], y0 = local[i][1], x1 = local[(i + 1) % n][0], y1 = local[(i + 1) % n][1];
      var cr = x0 * y1 - x1 * y0;
      A += cr; cx += (x0 + x1) * cr; cy += (y0 + y1) * cr;
    }
    if (Math.abs(A) < 1e-12) { cx = 0; cy = 0; } else { cx /= 3 * A; cy /= 3 * A; }
    var th = p[2] * Math.PI / 180, co = Math.cos(th), si = Math.sin(th);
    return [p[0] + co * cx - si * cy, p[1] + si * cx + co * cy];
  }
  function drawObject(k, p) {
    var o = objEls[k];
    if (o.drawn && o.drawn[0] === p[0] && o.drawn[1] === p[1] && o.drawn[2] === p[2]) return;
    o.drawn = p;
    o.path.setAttribute("transform", poseTransform(p));
    var lc = centroid(D.objects[k].local, p);
    o.text.setAttribute("x", lc[0]);
    o.text.setAttribute("y", -lc[1]);
    o.g.setAttribute("data-x", exact(p[0]));
    o.g.setAttribute("data-y", exact(p[1]));
    o.g.setAttribute("data-theta", exact(p[2]));
  }

  // --- legend ---
  (function legend() {
    var items = [["goal (dashed)", '<path d="M1 6H23" stroke="#555" stroke-dasharray="5 3" fill="none"/>'],
      ["move to goal", '<path d="M1 6H19" stroke="#1b1b1b" stroke-width="2"/><path d="M17 2L23 6L17 10z" fill="#1b1b1b"/>'],
      ["move to buffer", '<path d="M1 6H19" stroke="#d1001f" stroke-width="2" stroke-dasharray="5 2"/><path d="M17 2L23 6L17 10z" fill="#d1001f"/>'],
      ["tool, empty", '<path d="M1 6H23" stroke="#8c8c8c" stroke-dasharray="3 3"/>']];
    var box = $("legend");
    items.forEach(function (it) {
      var span = document.createElement("span");
      span.innerHTML = '<svg width="24" height="12" aria-hidden="true">' + it[1] + "</svg> ";
      span.appendChild(document.createTextNode(it[0]));
      box.appendChild(span);
    });
  })();

  // --- step table ---
  var tbody = document.querySelector("#steps tbody");
  var rows = [];
  function cell(tr, text, cls) {
    var td = document.createElement("td");
    td.textContent = text;
    if (cls) td.className = cls;
    tr.appendChild(td);
  }
  var frag = document.createDocumentFragment();
  var tr0 = document.createElement("tr");
  tr0.setAttribute("data-step", "0");
  cell(tr0, "0"); cell(tr0, "start"); cell(tr0, ""); cell(tr0, ""); cell(tr0, ""); cell(tr0, fmt(0));
  frag.appendChild(tr0); rows.push(tr0);
  D.actions.forEach(function (a, i) {
    var tr = document.createElement("tr");
    tr.setAttribute("data-step", String(i + 1));
    tr.setAttribute("data-object", String(a.id));
    if (a.invalid) { tr.className = "invalid"; tr.title = "invalid: " + a.invalid; }
    cell(tr, String(i + 1)); cell(tr, String(a.id)); cell(tr, a.to, a.to === "buffer" ? "buffer" : "");
    cell(tr, fmtPose(a.pick)); cell(tr, fmtPose(a.place)); cell(tr, fmt(D.path[i + 1]));
    frag.appendChild(tr); rows.push(tr);
  });
  tbody.appendChild(frag);
  tbody.addEventListener("click", function (ev) {
    var tr = ev.target.closest("tr");
    if (tr) { pause(); go(+tr.getAttribute("data-step")); }
  });

  // --- state and drawing of a step ---
  var step = 0, playing = false, anim = null, selected = -1;
  var slider = $("slider");
  slider.max = String(N);
  $("step-total").textContent = String(N);
  root.setAttribute("data-steps", String(N));

  // Legs already travelled: one line per leg, built once and shown as the steps pass (a change
  // of one small element repaints only its box, a long path would repaint the whole drawing).
  var legs = [];   // legs[i]: the lines of action i (empty leg, loaded leg); legs[N]: home
  (function () {
    var prev = D.home;
    for (var i = 0; i < N; i++) {
      var a = D.actions[i], mine = [];
      if (prev) mine.push(el("line", { "class": "trail leg-empty", x1: prev[0], y1: -prev[1],
        x2: a.pick[0], y2: -a.pick[1], visibility: "hidden" }, gTrails));
      mine.push(el("line", { "class": "trail " + (a.to === "goal" ? "leg-goal" : "leg-buffer"),
        x1: a.pick[0], y1: -a.pick[1], x2: a.place[0], y2: -a.place[1], visibility: "hidden" }, gTrails));
      legs.push(mine);
      prev = a.place;
    }
    legs.push(N && D.home ? [el("line", { "class": "trail leg-empty", x1: prev[0], y1: -prev[1],
      x2: D.home[0], y2: -D.home[1], visibility: "hidden" }, gTrails)] : []);
  })();
  var legsShown = 0;
  function trails(t) {
    var upto = t === N ? N + 1 : t;
    for (var i = Math.min(upto, legsShown); i < Math.max(upto, legsShown); i++) {
      for (var j = 0; j < legs[i].length; j++) legs[i][j].setAttribute("visibility", i < upto ? "visible" : "hidden");
    }
    legsShown = upto;
  }
  // Buffer poses, one dotted outline per buffer move, shown once that move is done: a record of
  // where objects were parked. Built once; a step change only toggles the ones in between.
  var bufEls = D.actions.map(function (a) {
    if (a.to !== "buffer" || a.object < 0) return null;
    var o = D.objects[a.object];
    return el("path", { "class": "buffer-pose", d: localPath(o.local), transform: poseTransform(a.place),
      stroke: o.color, visibility: "hidden" }, gBuf);
  });
  var bufShown = 0;
  function buffersUpTo(t) {
    for (var i = Math.min(t, bufShown); i < Math.max(t, bufShown); i++) {
      if (bufEls[i]) bufEls[i].setAttribute("visibility", i < t ? "visible" : "hidden");
    }
    bufShown = t;
  }
  function attr(e, k, v) {
    v = String(v);
    if (e.getAttribute(k) !== v) e.setAttribute(k, v);
  }
  function showCurrent(t, tween) {
    // The action that led to step t: its pick ghost, the empty leg to it and the move arrow.
    if (t < 1) {
      attr(ghost, "visibility", "hidden"); attr(curEmpty, "visibility", "hidden");
      attr(curMove, "visibility", "hidden");
      attr(tool, "visibility", "hidden");
      return;
    }
    var a = D.actions[t - 1];
    var prev = t > 1 ? D.actions[t - 2].place : D.home;
    if (a.object >= 0) {
      attr(ghost, "d", localPath(D.objects[a.object].local));
      attr(ghost, "transform", poseTransform(a.pick));
      attr(ghost, "visibility", "visible");
    }
    if (prev) {
      attr(curEmpty, "x1", prev[0]); attr(curEmpty, "y1", -prev[1]);
      attr(curEmpty, "x2", a.pick[0]); attr(curEmpty, "y2", -a.pick[1]);
      attr(curEmpty, "visibility", "visible");
    } else attr(curEmpty, "visibility", "hidden");
    attr(curMove, "x1", a.pick[0]); attr(curMove, "y1", -a.pick[1]);
    attr(curMove, "x2", a.place[0]); attr(curMove, "y2", -a.place[1]);
    attr(curMove, "class", "trail " + (a.to === "goal" ? "goal-move" : "buffer-move"));
    attr(curMove, "marker-end", "url(#head-" + a.to + ")");
    attr(curMove, "visibility", tween ? "hidden" : "visible");
    // The tool is drawn while it travels; at rest it would hide the object's label.
    if (tween) { attr(tool, "cx", tween[0]); attr(tool, "cy", -tween[1]); }
    attr(tool, "visibility", tween ? "visible" : "hidden");
  }
  function go(t) {
    t = Math.max(0, Math.min(N, Math.round(t)));
    if (anim) { anim = null; }
    var changed = t !== step || !drawnOnce;
    step = t;
    drawnOnce = true;
    for (var k = 0; k < M; k++) drawObject(k, poseAt(t, k));
    showCurrent(t, null);
    if (!changed) return;
    // Only what differs from the last step is touched: every attribute set costs a repaint.
    var a = t > 0 ? D.actions[t - 1] : null;
    var mv = a && a.object >= 0 ? a.object : -1;
    if (mv !== movingObj) {
      if (movingObj >= 0) objEls[movingObj].g.classList.remove("moving");
      if (mv >= 0) objEls[mv].g.classList.add("moving");
      movingObj = mv;
    }
    trails(t);
    buffersUpTo(t);
    status(t);
  }
  var drawnOnce = false, movingObj = -1;
  var currentRow = null;
  function status(t) {
    root.setAttribute("data-step", String(t));
    slider.value = String(t);
    $("step-counter").textContent = String(t);
    $("path-length").textContent = fmt(D.path[t]) + (D.units ? " " + D.units : "");
    var note = $("step-note");
    var a = t > 0 ? D.actions[t - 1] : null;
    note.textContent = a ? (a.invalid ? "invalid: " + a.invalid : "object " + a.id + " \u2192 " + a.to) : "start";
    note.className = a && a.invalid ? "invalid" : "";
    if (currentRow) { currentRow.classList.remove("current"); currentRow.removeAttribute("aria-current"); }
    currentRow = rows[t];
    currentRow.classList.add("current");
    currentRow.setAttribute("aria-current", "step");
    scrollRow();
    if (selected >= 0) info(selected);
  }
  // Scrolling reads the layout: once per frame at most, not once per step.
  var scrollPending = false;
  function scrollRow() {
    if (scrollPending) return;
    scrollPending = true;
    requestAnimationFrame(function () {
      scrollPending = false;
      var tr = currentRow, box = $("table-box"), head = box.querySelector("thead").offsetHeight;
      var top = tr.offsetTop;
      if (top - head < box.scrollTop) box.scrollTop = top - head;
      else if (top + tr.offsetHeight > box.scrollTop + box.clientHeight) box.scrollTop = top + tr.offsetHeight - box.clientHeight;
    });
  }

  // --- playing: each action tweened, the tool's empty leg first, then the carried object ---
  function lerpPose(p, q, f) {
    var d = ((q[2] - p[2]) % 360 + 540) % 360 - 180;   // the short way round
    return [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), p[2] + f * d];
  }
  function frame(now) {
    if (!playing) return;
    if (!anim) {
      if (step >= N) { pause(); return; }
      go(step + 1);                        // the step in progress is the current one
      anim = { t: step, start: now };
    }
    var dur = BASE_MS / +$("speed").value;
    var f = Math.min(1, (now - anim.start) / dur);
    var a = D.actions[anim.t - 1];
    var prev = anim.t > 1 ? D.actions[anim.t - 2].place : (D.home || a.pick);
    if (f < EMPTY_SHARE) {
      var g = f / EMPTY_SHARE;
      if (a.object >= 0) drawObject(a.object, a.pick.slice());
      showCurrent(anim.t, [prev[0] + g * (a.pick[0] - prev[0]), prev[1] + g * (a.pick[1] - prev[1])]);
    } else {
      var h = (f - EMPTY_SHARE) / (1 - EMPTY_SHARE);
      var p = lerpPose(a.pick, a.place, h);
      if (a.object >= 0) drawObject(a.object, f >= 1 ? a.place.slice() : p);
      showCurrent(anim.t, f >= 1 ? null : p);
    }
    if (f >= 1) anim = null;
    requestAnimationFrame(frame);
  }
  function play() {
    if (playing) return;
    if (step >= N) go(0);
    playing = true;
    root.setAttribute("data-playing", "true");
    $("play").textContent = "pause";
    requestAnimationFrame(frame);
  }
  function pause() {
    if (!playing) return;
    playing = false;
    root.setAttribute("data-playing", "false");
    $("play").textContent = "play";
    if (anim) go(anim.t);                  // finish the action in progress at once
  }

  // --- object info on hover and click ---
  var tip = $("tooltip");
  function info(k) {
    var o = D.objects[k], box = $("info");
    box.setAttribute("data-object", String(o.id));
    box.textContent = "";
    var head = document.createElement("div");
    var sw = document.createElement("span");
    sw.className = "swatch"; sw.style.background = o.color;
    head.appendChild(sw);
    var b = document.createElement("b");
    b.textContent = "object " + o.id;
    head.appendChild(b);
    head.appendChild(document.createTextNode(" \u00b7 " + o.shape));
    box.appendChild(head);
    var dl = document.createElement("dl");
    function row(k2, v) {
      var dt = document.createElement("dt"), dd = document.createElement("dd");
      dt.textContent = k2; dd.textContent = v; dl.appendChild(dt); dl.appendChild(dd);
    }
    row("start", fmtPose(o.start));
    row("goal", fmtPose(o.goal));
    row("now", fmtPose(poseAt(step, k)));
    var mv = moves[k].map(function (s) { return s + " \u2192 " + D.actions[s - 1].to; });
    row("moves", mv.length ? mv.join(", ") : "none");
    box.appendChild(dl);
  }
  function select(k) {
    if (selected >= 0) {
      objEls[selected].g.classList.remove("selected");
      goalEls[selected].classList.remove("selected");
      rows.forEach(function (r) { r.classList.remove("of-selected"); });
    }
    selected = k === selected ? -1 : k;
    root.setAttribute("data-selected", selected >= 0 ? String(D.objects[selected].id) : "");
    if (selected < 0) return;
    objEls[selected].g.classList.add("selected");
    goalEls[selected].classList.add("selected");
    moves[selected].forEach(function (s) { rows[s].classList.add("of-selected"); });
    info(selected);
  }
  gObj.addEventListener("mouseover", function (ev) {
    var g = ev.target.closest(".obj");
    if (!g) return;
    var k = +g.getAttribute("data-index");
    var o = D.objects[k];
    tip.textContent = "object " + o.id + " \u00b7 " + moves[k].length + " move" + (moves[k].length === 1 ? "" : "s");
    tip.hidden = false;
    if (selected < 0) info(k);
  });
  gObj.addEventListener("mousemove", function (ev) {
    var r = $("stage-box").getBoundingClientRect();
    tip.style.left = (ev.clientX - r.left + 12) + "px";
    tip.style.top = (ev.clientY - r.top + 12) + "px";
  });
  gObj.addEventListener("mouseout", function (ev) {
    if (!ev.relatedTarget || !ev.relatedTarget.closest || !ev.relatedTarget.closest(".obj")) tip.hidden = true;
  });
  gObj.addEventListener("click", function (ev) {
    var g = ev.target.closest(".obj");
    if (g) select(+g.getAttribute("data-index"));
  });

  // --- controls ---
  $("play").addEventListener("click", function () { if (playing) pause(); else play(); });
  $("next").addEventListener("click", function () { pause(); go(step + 1); });
  $("prev").addEventListener("click", function () { pause(); go(step - 1); });
  $("first").addEventListener("click", function () { pause(); go(0); });
  $("last").addEventListener("click", function () { pause(); go(N); });
  slider.addEventListener("input", function () { pause(); go(+slider.value); });
  document.addEventListener("keydown", function (ev) {
    if (ev.target && (ev.target.tagName === "INPUT" || ev.target.tagName === "SELECT")) return;
    if (ev.key === " ") { ev.preventDefault(); if (playing) pause(); else play(); }
    else if (ev.key === "ArrowRight") { pause(); go(step + 1); }
    else if (ev.key === "ArrowLeft") { pause(); go(step - 1); }
    else if (ev.key === "Home") { pause(); go(0); }
    else if (ev.key === "End") { pause(); go(N); }
  });

  go(0);
  root.setAttribute("data-ready", "true");
  // A small scripting API (tests, the console): the same operations as the buttons.
  window.rearrangeViewer = {
    steps: N, go: function (t) { pause(); go(t); }, play: play, pause: pause,
    step: function () { return step; }, playing: function () { return playing; },
    pose: function (id) {
      for (var k = 0; k < M; k++) if (String(D.objects[k].id) === String(id)) return objEls[k].drawn.slice();
      return null;
    },
    select: function (id) {
      for (var k = 0; k < M; k++) if (String(D.objects[k].id) === String(id)) { select(k); return true; }
      return false;
    }
  };
})();
