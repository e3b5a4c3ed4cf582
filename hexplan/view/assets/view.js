// hexplan view: draws the page data (hexplan/view/data.py) of an episode log, or of a live run.
// Plain JS and SVG. Frame t of an episode is the state at its step t (before the decision);
// one more frame after the last step shows the end record (the outcome).
"use strict";
(function () {
  const SVG = "http://www.w3.org/2000/svg";
  const HEAT = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz-_"; // hexplan.agent.HEAT_ALPHABET
  const HEAT_STOPS = [[255, 255, 204], [254, 217, 118], [253, 141, 60], [227, 26, 28], [128, 0, 38]];
  const EMPTY = "#f3f3f0";
  const $ = (id) => document.getElementById(id);

  const data = JSON.parse($("hexplan-data").textContent);
  const view = { episode: 0, frame: 0, playing: false, timer: null, follow: !!data.live };
  let cells = []; // the SVG polygon of each cell id
  let layers = {};

  // -- small helpers ------------------------------------------------------------------------------

  function el(name, attrs, parent) {
    const node = document.createElementNS(SVG, name);
    for (const k in attrs) node.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(node);
    return node;
  }
  function text(node, value) { node.textContent = value == null ? "" : String(value); }
  function xy(cell) { return [data.arena.xy[2 * cell], -data.arena.xy[2 * cell + 1]]; }
  function fmt(x, digits) { return x == null ? "n/a" : Number(x).toFixed(digits); }
  function heatColour(level) {
    if (level <= 0) return EMPTY;
    const t = (level / 63) * (HEAT_STOPS.length - 1), i = Math.min(Math.floor(t), HEAT_STOPS.length - 2), f = t - i;
    const c = HEAT_STOPS[i].map((v, k) => Math.round(v + f * (HEAT_STOPS[i + 1][k] - v)));
    return "rgb(" + c.join(",") + ")";
  }
  function hexPoints(cell) {
    const [x, y] = xy(cell), r = 1 / Math.sqrt(3), pts = [];
    for (let k = 0; k < 6; k++) pts.push((x + r * Math.sin(k * Math.PI / 3)).toFixed(3) + "," + (y + r * Math.cos(k * Math.PI / 3)).toFixed(3));
    return pts.join(" ");
  }

  // -- the arena (drawn once) ---------------------------------------------------------------------

  function drawArena() {
    const a = data.arena, svg = $("arena");
    svg.textContent = "";
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let c = 0; c < a.cells; c++) {
      const [x, y] = xy(c);
      x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
    }
    svg.setAttribute("viewBox", [x0 - 1, y0 - 1, x1 - x0 + 2, y1 - y0 + 2].map((v) => v.toFixed(2)).join(" "));
    const obstacles = new Set(a.obstacles), g = el("g", { id: "cells" }, svg);
    cells = [];
    for (let c = 0; c < a.cells; c++) {
      const free = !obstacles.has(c);
      const p = el("polygon", { points: hexPoints(c), class: free ? "cell free" : "cell obstacle", "data-cell": c }, g);
      if (free) p.setAttribute("fill", EMPTY);
      el("title", {}, p).textContent = "cell " + c + (free ? "" : " (obstacle)");
      cells.push(p);
    }
    const marks = el("g", { id: "marks" }, svg);
    for (const c of a.lppo) { const [x, y] = xy(c); el("circle", { cx: x, cy: y, r: 0.22, class: "lppo", "data-cell": c }, marks); }
    if (a.start >= 0) { const [x, y] = xy(a.start); el("rect", { x: x - 0.4, y: y - 0.4, width: 0.8, height: 0.8, class: "start", id: "start" }, marks); }
    if (a.goal >= 0) { el("polygon", { points: hexPoints(a.goal), class: "goal", id: "goal" }, marks); }
    layers = {
      tracks: el("g", { id: "tracks" }, svg), options: el("g", { id: "options-layer" }, svg),
      move: el("line", { id: "move", visibility: "hidden" }, svg),
      option: el("circle", { id: "option", r: 0.5, visibility: "hidden", "data-cell": -1 }, svg),
      predator: el("circle", { id: "predator", r: 0.42, visibility: "hidden", "data-cell": -1, "data-seen": "false" }, svg),
      prey: el("circle", { id: "prey", r: 0.4, visibility: "hidden", "data-cell": -1 }, svg),
    };
  }

  // -- frames -------------------------------------------------------------------------------------

  function episode() { return data.episodes[view.episode] || null; }
  function frameCount(ep) { return ep ? ep.steps.length + (ep.end && ep.end.prey >= 0 ? 1 : 0) : 0; }

  // The state at frame t: cells of both animals, whether the prey saw the predator, the step record.
  function frameAt(ep, t) {
    if (t < ep.steps.length) { const s = ep.steps[t]; return { prey: s.prey, predator: s.predator, seen: s.seen, step: s }; }
    return { prey: ep.end.prey, predator: ep.end.predator, seen: false, step: null, end: true };
  }

  function place(node, cell) {
    if (cell == null || cell < 0) { node.setAttribute("visibility", "hidden"); node.setAttribute("data-cell", -1); return; }
    const [x, y] = xy(cell);
    node.setAttribute("cx", x); node.setAttribute("cy", y);
    node.setAttribute("visibility", "visible"); node.setAttribute("data-cell", cell);
  }

  function drawTracks(ep, t) {
    const g = layers.tracks;
    g.textContent = "";
    const prey = [];
    for (let i = 0; i <= t; i++) prey.push(xy(frameAt(ep, i).prey).join(","));
    el("polyline", { points: prey.join(" "), class: "track prey" }, g);
    for (let i = 1; i <= t; i++) { // a predator segment is solid when the prey saw it at the segment's end
      const a = frameAt(ep, i - 1), b = frameAt(ep, i);
      if (a.predator < 0 || b.predator < 0) continue;
      const [xa, ya] = xy(a.predator), [xb, yb] = xy(b.predator);
      el("line", { x1: xa, y1: ya, x2: xb, y2: yb, class: "track " + (b.seen ? "seen" : "hidden") }, g);
    }
  }

  function drawHeat(step) {
    const levels = step && step.heat ? step.heat : "";
    for (let c = 0; c < cells.length; c++) {
      if (cells[c].classList.contains("obstacle")) continue;
      cells[c].setAttribute("fill", heatColour(c < levels.length ? HEAT.indexOf(levels[c]) : 0));
      cells[c].setAttribute("data-level", c < levels.length ? HEAT.indexOf(levels[c]) : 0);
    }
  }

  function drawDecision(step) {
    const g = layers.options;
    g.textContent = "";
    const rows = $("options").tBodies[0];
    rows.textContent = "";
    if (!step || step.decision < 0) {
      layers.move.setAttribute("visibility", "hidden"); place(layers.option, -1);
      text($("decision-text"), step ? "no decision in the log" : "");
      return;
    }
    const [px, py] = xy(step.prey), [mx, my] = xy(step.decision);
    for (const [k, v] of Object.entries({ x1: px, y1: py, x2: mx, y2: my })) layers.move.setAttribute(k, v);
    layers.move.setAttribute("visibility", "visible");
    place(layers.option, step.option);
    if (step.option >= 0 && step.option !== step.decision) {
      const [ox, oy] = xy(step.option);
      el("line", { x1: px, y1: py, x2: ox, y2: oy, class: "option-line" }, g);
    }
    for (const [target, move, visits, value] of step.options) {
      if (target !== step.option) { const [x, y] = xy(target); el("circle", { cx: x, cy: y, r: 0.34, class: "other-option", "data-cell": target }, g); }
      const tr = rows.insertRow();
      if (target === step.option) tr.className = "chosen";
      for (const v of [target, move, visits, fmt(value, 3)]) text(tr.insertCell(), v);
    }
    const what = step.decision === step.prey ? "stay at " + step.prey : "move to " + step.decision;
    const parts = [what + (step.option >= 0 && step.option !== step.decision ? ", heading for option " + step.option : "")];
    if (step.reason) parts.push("(" + step.reason + ")");
    parts.push("\u2014 " + (step.branches == null ? "?" : step.branches) + " branches, " + fmt(step.ms, 2) + " ms");
    if (!step.options.length) parts.push("\u2014 no options reported");
    text($("decision-text"), parts.join(" "));
  }

  function drawBelief(step) {
    const dl = $("belief");
    dl.textContent = "";
    const entries = step ? Object.entries(step.belief) : [];
    if (step && !step.heat) entries.unshift(["heat map", "none in the log"]);
    for (const [k, v] of entries) {
      text(dl.appendChild(document.createElement("dt")), k);
      text(dl.appendChild(document.createElement("dd")), typeof v === "number" && !Number.isInteger(v) ? fmt(v, 4) : v);
    }
  }

  function render() {
    const ep = episode(), n = frameCount(ep), scrub = $("scrub");
    scrub.max = Math.max(n - 1, 0);
    if (!ep || n === 0) { text($("step-label"), data.arena ? "no step yet" : "nothing to draw"); return; }
    view.frame = Math.max(0, Math.min(view.frame, n - 1));
    scrub.value = view.frame;
    const f = frameAt(ep, view.frame);
    place(layers.prey, f.prey);
    place(layers.predator, f.predator);
    layers.predator.setAttribute("class", f.seen ? "seen" : "hidden");
    layers.predator.setAttribute("data-seen", f.seen ? "true" : "false");
    drawTracks(ep, view.frame);
    drawHeat(f.step || ep.steps[ep.steps.length - 1]);
    drawDecision(f.step);
    drawBelief(f.step);
    const stepNumber = f.step ? f.step.step : (ep.end.steps != null ? ep.end.steps : ep.steps.length);
    text($("step-label"), "episode " + ep.index + " \u00b7 step " + stepNumber + " (frame " + (view.frame + 1) + " of " + n + ")");
    const sight = f.predator < 0 ? "predator: not known" : (f.seen ? "predator seen at " + f.predator : "predator hidden (true cell " + f.predator + ")");
    text($("sight"), "prey at " + f.prey + " \u00b7 " + sight + (f.step && f.step.stale ? " \u00b7 stale tracking" : ""));
    const out = $("outcome");
    if (ep.end) {
      text(out, (f.end ? "" : "outcome: ") + ep.end.outcome + " after " + (ep.end.steps == null ? "?" : ep.end.steps) + " steps");
      out.className = ep.end.outcome;
    } else { text(out, data.live ? "playing" : "no end record"); out.className = ""; }
  }

  // -- controls -----------------------------------------------------------------------------------

  function go(frame) { view.frame = frame; if (data.live) view.follow = frame >= frameCount(episode()) - 1; $("follow").checked = view.follow; render(); }
  function speed() { return Number($("speed").value); }
  function play(on) {
    view.playing = on;
    text($("play"), on ? "\u23f8" : "\u25b6");
    clearInterval(view.timer);
    if (!on) return;
    if (view.frame >= frameCount(episode()) - 1) go(0);
    view.timer = setInterval(() => {
      if (view.frame >= frameCount(episode()) - 1) { if (!data.live) play(false); return; }
      go(view.frame + 1);
    }, 1000 / speed());
  }
  function chooseEpisode(i) {
    if (i < 0 || i >= data.episodes.length) return;
    view.episode = i; $("episode").value = i; view.frame = 0; render();
  }
  function fillEpisodes() {
    const select = $("episode");
    while (select.options.length < data.episodes.length) {
      const ep = data.episodes[select.options.length], o = document.createElement("option");
      o.value = select.options.length;
      select.appendChild(o);
    }
    data.episodes.forEach((ep, i) => text(select.options[i], ep.index + (ep.end ? " \u00b7 " + ep.end.outcome : "")));
    select.value = view.episode;
  }
  function stepSpeed(by) {
    const s = $("speed"); s.selectedIndex = Math.max(0, Math.min(s.options.length - 1, s.selectedIndex + by));
    if (view.playing) play(true);
  }

  function bind() {
    $("prev").addEventListener("click", () => go(view.frame - 1));
    $("next").addEventListener("click", () => go(view.frame + 1));
    $("play").addEventListener("click", () => play(!view.playing));
    $("scrub").addEventListener("input", (e) => go(Number(e.target.value)));
    $("speed").addEventListener("change", () => { if (view.playing) play(true); });
    $("episode").addEventListener("change", (e) => chooseEpisode(Number(e.target.value)));
    $("follow").addEventListener("change", (e) => { view.follow = e.target.checked; if (view.follow) go(frameCount(episode()) - 1); });
    document.addEventListener("keydown", (e) => {
      if (e.target.tagName === "SELECT" || e.target.tagName === "INPUT" && e.target.type !== "range") return;
      const big = e.shiftKey ? 10 : 1;
      const keys = {
        ArrowRight: () => go(view.frame + big), ArrowLeft: () => go(view.frame - big), " ": () => play(!view.playing),
        Home: () => go(0), End: () => go(frameCount(episode()) - 1),
        "[": () => chooseEpisode(view.episode - 1), "]": () => chooseEpisode(view.episode + 1),
        "+": () => stepSpeed(1), "=": () => stepSpeed(1), "-": () => stepSpeed(-1),
      };
      if (keys[e.key]) { e.preventDefault(); keys[e.key](); }
    });
  }

  function showHeader() {
    const r = data.run || {}, a = data.arena;
    text($("title"), a ? (a.name || "arena") + (a.rules ? " (" + a.rules + ")" : "") : "hexplan view");
    const budget = [r.branches ? r.branches + " branches" : "", r.ms ? r.ms + " ms" : ""].filter(Boolean).join(" + ");
    text($("subtitle"), [r.planner ? "planner " + r.planner : "", budget, r.filter ? "filter " + r.filter : "",
      r.transport ? "transport " + r.transport : "", r.seed != null ? "seed " + r.seed : "", data.source].filter(Boolean).join(" \u00b7 "));
  }
  function showNotes() {
    const ul = $("notes");
    ul.textContent = "";
    for (const n of data.notes) text(ul.appendChild(document.createElement("li")), n);
  }

  // -- live: page events from the server (hexplan/view/live.py) -------------------------------------

  function apply(ev) {
    if (ev.kind === "run") { data.arena = ev.arena; data.run = ev.run; drawArena(); showHeader(); }
    else if (ev.kind === "episode") { data.episodes.push({ index: ev.index, steps: [], end: null }); fillEpisodes(); }
    else if (ev.kind === "step" || ev.kind === "end") {
      const i = data.episodes.findIndex((e) => e.index === ev.episode);
      if (i < 0) return;
      if (ev.kind === "step") data.episodes[i].steps.push(ev.step); else { data.episodes[i].end = ev.end; fillEpisodes(); }
      if (view.follow) { view.episode = i; $("episode").value = i; view.frame = frameCount(data.episodes[i]) - 1; }
      if (view.episode === i) renderSoon();
    } else if (ev.kind === "note") { data.notes.push(ev.text); showNotes(); }
    else if (ev.kind === "closed") { stop("the run has finished: live feed closed (the page keeps what it received)"); }
  }
  // A lockstep run sends a hundred steps a second: draw at most every LIVE_MS (and only when the tab
  // is visible: requestAnimationFrame waits), so that the browser leaves the planner its cores.
  const LIVE_MS = 100;
  let drawing = false, lastDrawn = 0;
  function renderSoon() {
    if (drawing) return;
    drawing = true;
    setTimeout(() => requestAnimationFrame(() => { drawing = false; lastDrawn = performance.now(); render(); }),
      Math.max(0, LIVE_MS - (performance.now() - lastDrawn)));
  }
  let source = null;
  function stop(why) { if (source) source.close(); source = null; text($("live-status"), why); }
  function connect() {
    $("follow-box").hidden = false;
    text($("live-status"), "live: connecting");
    source = new EventSource("events");
    source.onopen = () => text($("live-status"), "live");
    source.onmessage = (e) => apply(JSON.parse(e.data));
    source.onerror = () => stop("live feed lost (the run ended or its server stopped); the page keeps what it received");
  }

  if (data.arena) drawArena();
  showHeader(); showNotes(); fillEpisodes(); bind(); render();
  if (data.live) connect();
})();
