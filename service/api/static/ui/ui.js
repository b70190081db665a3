// hopper-rrt dashboard: the pages' behaviour. Every change of state goes through the REST API (the same
// routes and rules as any client), with the session's CSRF header; text from the server is set with
// textContent, never as HTML.
"use strict";

const $ = (sel, root = document) => root.querySelector(sel);
const $$ = (sel, root = document) => Array.from(root.querySelectorAll(sel));
const meta = (name) => (document.querySelector(`meta[name="${name}"]`) || {}).content || "";
const pageData = () => { const el = $("#page-data"); return el ? JSON.parse(el.textContent) : {}; };

// ------------------------------------------------------------------ the REST API
async function api(method, url, body) {
  const headers = { "Accept": "application/json" };
  if (meta("csrf-token")) headers[meta("csrf-header")] = meta("csrf-token");
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(url, { method, headers, credentials: "same-origin",
                                 body: body === undefined ? undefined : JSON.stringify(body) });
  let data = null;
  try { data = await res.json(); } catch (e) { data = null; }
  return { ok: res.ok, status: res.status, data, headers: res.headers };
}

function errorText(r) {
  const d = r.data && r.data.detail;
  if (Array.isArray(d)) return d.map((e) => `${(e.loc || []).slice(1).join(".") || "request"}: ${e.msg}`).join("; ");
  if (typeof d === "string") return `${r.status}: ${d}`;
  return `${r.status}: the server answered without a reason`;
}

function setError(form, message) {
  const el = (form && form.querySelector("[data-error]")) || $("#action-error") || $("#session-error");
  if (el) el.textContent = message || "";
}

const num = (form, name) => { const v = form.elements[name].value; return v === "" ? undefined : Number(v); };

// ------------------------------------------------------------------ plots
const PLOT_CONFIG = { displaylogo: false, responsive: true };
const BASE_LAYOUT = { margin: { l: 60, r: 20, t: 30, b: 50 }, legend: { orientation: "h", y: -0.2 },
                      font: { family: "system-ui, sans-serif", size: 12 } };

function plot(id, traces, layout) {
  const el = typeof id === "string" ? document.getElementById(id) : id;
  if (!el || typeof Plotly === "undefined") return null;
  Plotly.react(el, traces, Object.assign({}, BASE_LAYOUT, layout || {}), PLOT_CONFIG);
  return el;
}

function csvOf(el) {
  // every trace's points: trace name, x, y, and the hover text (where the trace has one)
  const rows = [["trace", "x", "y", "text"]];
  for (const t of el.data || []) {
    const xs = t.x || [], ys = t.y || [];
    for (let i = 0; i < Math.max(xs.length, ys.length); i++) {
      if (xs[i] === null || ys[i] === null) continue;  // segment breaks
      const text = Array.isArray(t.text) ? t.text[i] : "";
      rows.push([t.name || "", xs[i] ?? "", ys[i] ?? "", (text || "").replace(/<br>/g, "; ")]);
    }
  }
  return rows.map((r) => r.map((v) => { const s = String(v); return /[",\n]/.test(s) ? `"${s.replace(/"/g, '""')}"` : s; })
    .join(",")).join("\n") + "\n";
}

function download(name, blob) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

document.addEventListener("click", (ev) => {
  const png = ev.target.closest("[data-png]"), csv = ev.target.closest("[data-csv]");
  if (png) Plotly.downloadImage(document.getElementById(png.dataset.png), { format: "png", filename: png.dataset.name });
  if (csv) download(`${csv.dataset.name}.csv`, new Blob([csvOf(document.getElementById(csv.dataset.csv))], { type: "text/csv" }));
});

function ellipse(center, a, b, style) {
  return Object.assign({ type: "circle", xref: "x", yref: "y", x0: center[0] - a, x1: center[0] + a,
                         y0: center[1] - b, y1: center[1] + b, line: { color: "#3b6ea8", width: 1 } }, style || {});
}

// ------------------------------------------------------------------ every page
function initCommon() {
  // GET forms: leave out empty fields (an empty number is not a value the server should see)
  for (const form of $$("form[method=get]")) {
    form.addEventListener("submit", (ev) => {
      ev.preventDefault();
      const params = new URLSearchParams();
      for (const [k, v] of new FormData(form)) if (v !== "") params.append(k, v);
      window.location.href = `${form.getAttribute("action")}?${params}`;
    });
  }
  const login = $("#login-form");
  if (login) login.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const r = await api("POST", "/ui/session", { token: $("#login-token").value });
    if (!r.ok) { $("#session-error").textContent = errorText(r); return; }
    const next = $("#after-login");  // the login page: on to where the visitor was going
    if (next) window.location.href = next.getAttribute("href"); else window.location.reload();
  });
  const logout = $("#logout");
  if (logout) logout.addEventListener("click", async () => { await api("DELETE", "/ui/session"); window.location.reload(); });
  if (document.body.dataset.tokenSet === "true" && document.body.dataset.loggedIn !== "true") {
    for (const b of $$("form.card button.primary, [data-action]")) b.title = "log in with the token first";
  }
  const region = $("#live-region"), live = $("#live");
  if (region && live) {
    setInterval(async () => {
      if (!live.checked || document.hidden) return;
      const res = await fetch(region.dataset.fragment, { credentials: "same-origin" });
      if (res.ok) region.innerHTML = await res.text();  // a server-rendered fragment (escaped there)
    }, 2000);
  }
}

async function refreshRegion() {
  const region = $("#live-region");
  if (!region) return;
  const res = await fetch(region.dataset.fragment, { credentials: "same-origin" });
  if (res.ok) region.innerHTML = await res.text();
}

// ------------------------------------------------------------------ jobs
function initJobs() {
  document.addEventListener("click", async (ev) => {
    const b = ev.target.closest("[data-action]");
    if (!b) return;
    const id = b.dataset.id, action = b.dataset.action;
    if (action === "delete" && !window.confirm(`Delete job ${id} and its rows?`)) return;
    const r = action === "delete" ? await api("DELETE", `/jobs/${id}`) : await api("POST", `/jobs/${id}/${action}`);
    setError(null, r.ok ? "" : errorText(r));
    refreshRegion();
  });
  const opt = $("#optimise-form");
  opt.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const points = opt.elements.fixed_points.value.split(/\n|;/).map((l) => l.trim()).filter(Boolean)
      .map((l) => l.split(/[\s,]+/).filter(Boolean).map(Number));
    const body = { robot: opt.elements.robot.value, paper: opt.elements.paper.checked, fixed_points: points,
                   alpha: num(opt, "alpha"), seed: num(opt, "seed") };
    const random = num(opt, "random");
    if (random !== undefined) body.random = random; else body.grid = [num(opt, "levels"), num(opt, "angles")];
    const r = await api("POST", "/jobs/optimise", body);
    setError(opt, r.ok ? "" : errorText(r));
    if (r.ok) { opt.querySelector("[data-error]").textContent = `job ${r.data.job_id} ${r.data.status}`; refreshRegion(); }
  });
  const train = $("#train-form");
  train.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const ids = train.elements.job_ids.value.split(/[\s,]+/).filter(Boolean).map(Number);
    const r = await api("POST", "/jobs/train", { robot: train.elements.robot.value, job_ids: ids, epochs: num(train, "epochs"),
                                                  ensemble: num(train, "ensemble"), seed: num(train, "seed") });
    setError(train, r.ok ? "" : errorText(r));
    if (r.ok) { train.querySelector("[data-error]").textContent = `job ${r.data.job_id} ${r.data.status}`; refreshRegion(); }
  });
}

// ------------------------------------------------------------------ a job
function initJob() {
  const d = pageData();
  if (!d.rows) return;
  const fmt = (v, p) => (v === null || v === undefined ? "—" : Number(v).toFixed(p));
  const hover = (r) => `ẋ ${fmt(r.xdot, 4)}, y ${fmt(r.y, 4)}<br>${r.status}${r.feasible ? "" : " (infeasible)"}` +
    `<br>θ ${fmt(r.theta, 5)}, P_c ${fmt(r.p_c, 1)}, P_r ${fmt(r.p_r, 1)}<br>MCOT ${fmt(r.mcot, 5)}, V_k+1 ${fmt(r.v_next, 4)}`;
  const ok = d.rows.filter((r) => r.feasible), bad = d.rows.filter((r) => !r.feasible);
  const traces = [{ type: "scatter", mode: "markers", name: "feasible (colour: MCOT)", meta: "rows",
                    x: ok.map((r) => r.xdot), y: ok.map((r) => r.y), text: ok.map(hover), hoverinfo: "text",
                    marker: { symbol: "circle", size: 8, color: ok.map((r) => r.mcot), colorscale: "Viridis",
                              showscale: true, colorbar: { title: { text: "MCOT" } } } }];
  const statuses = [...new Set(bad.map((r) => r.status))];
  const symbols = ["x", "triangle-up", "square", "diamond", "cross"];
  statuses.forEach((s, i) => {
    const mine = bad.filter((r) => r.status === s);
    traces.push({ type: "scatter", mode: "markers", name: `infeasible: ${s}`, meta: "rows",
                  x: mine.map((r) => r.xdot), y: mine.map((r) => r.y), text: mine.map(hover), hoverinfo: "text",
                  marker: { symbol: symbols[i % symbols.length], size: 9, color: "#b3261e", line: { width: 1 } } });
  });
  if (d.fixed_point) traces.push({ type: "scatter", mode: "markers", name: "fixed point", x: [d.fixed_point[0]],
                                   y: [d.fixed_point[1]], marker: { symbol: "cross-thin", size: 14, line: { width: 2, color: "#000" } } });
  const shapes = d.fixed_point ? [ellipse(d.fixed_point, d.ellipse.d_xdot, d.ellipse.d_y, { line: { dash: "dot", color: "#555" } })] : [];
  plot("scatter", traces, { xaxis: { title: { text: "ẋ at the apex (m/s)" } }, yaxis: { title: { text: "y at the apex (m)" }, scaleanchor: undefined },
                            shapes, hovermode: "closest" });
}

// ------------------------------------------------------------------ the table
function initTable() {
  const jump = $("#jump-form");
  if (jump) jump.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const input = jump.elements.page, limit = Number(input.dataset.limit);
    const page = Math.min(Math.max(1, Number(input.value) || 1), Number(input.max) || 1);
    window.location.href = `${jump.dataset.href}offset=${(page - 1) * limit}`;
  });
}

// ------------------------------------------------------------------ policies
function initPolicies() {
  const d = pageData();
  for (const el of $$("[data-fig5]")) {
    const runs = d.validation[el.dataset.fig5] || [];
    plot(el, runs.map((v) => ({ type: "bar", name: `(${v.fixed_point[0]}, ${v.fixed_point[1]})`, x: d.bins, y: v.bins,
                                 text: v.bins.map((b) => `${(100 * b).toFixed(1)} %`), textposition: "outside" })),
         { barmode: "group", yaxis: { title: { text: "share of initial conditions" }, range: [0, 1.1] },
           xaxis: { title: { text: "V(x_k+1) after one step" } } });
  }
}

// ------------------------------------------------------------------ planning
function planTraces(plan, start, goal, space) {
  const traces = [], shapes = [];
  const tree = plan && plan.tree ? plan.tree : [];
  if (tree.length) {
    const xs = [], ys = [];
    for (const n of tree) if (n.parent >= 0) { const p = tree[n.parent].state; xs.push(p[0], n.state[0], null); ys.push(p[1], n.state[1], null); }
    traces.push({ type: "scatter", mode: "lines", name: `tree (${tree.length} nodes)`, x: xs, y: ys, hoverinfo: "skip",
                  line: { color: "rgba(120,120,120,0.55)", width: 1 } });
  }
  if (plan) {
    for (const s of plan.steps) shapes.push(ellipse(s.fixed_point, space.d_xdot, space.d_y));
    let path = [start].concat(plan.steps.map((s) => s.next_state));
    if (!plan.found && plan.closest && plan.closest.index !== null && tree.length) {
      path = []; let i = plan.closest.index;
      while (i !== -1) { path.unshift(tree[i].state); i = tree[i].parent; }
    }
    traces.push({ type: "scatter", mode: "lines+markers", name: plan.found ? `path (${plan.n_steps} steps)` : "path to the closest node",
                  meta: "path", x: path.map((p) => p[0]), y: path.map((p) => p[1]), line: { color: "#000", width: 2 },
                  marker: { size: 6 }, text: path.map((p, k) => `apex ${k}: (${p[0].toFixed(3)}, ${p[1].toFixed(3)})`), hoverinfo: "text" });
    if (plan.steps.length) traces.push({ type: "scatter", mode: "markers", name: "fixed points (ROA: V ≤ c)",
      x: plan.steps.map((s) => s.fixed_point[0]), y: plan.steps.map((s) => s.fixed_point[1]),
      marker: { symbol: "cross-thin", size: 10, line: { width: 2, color: "#3b6ea8" } } });
  }
  const g = Math.sqrt(space.goal_v);
  if (goal) shapes.push(ellipse(goal, space.d_xdot * g, space.d_y * g, { fillcolor: "rgba(176,48,48,0.15)", line: { color: "#b03030", dash: "dash" } }));
  shapes.push({ type: "line", xref: "paper", x0: 0, x1: 1, yref: "y", y0: space.min_height, y1: space.min_height, line: { color: "#999", dash: "dot" } });
  if (start) traces.push({ type: "scatter", mode: "markers", name: "start", x: [start[0]], y: [start[1]], marker: { symbol: "circle", size: 12, color: "#2a8a2a" } });
  if (goal) traces.push({ type: "scatter", mode: "markers", name: "goal (V ≤ 0.1)", x: [goal[0]], y: [goal[1]], marker: { symbol: "star", size: 14, color: "#b03030" } });
  return { traces, shapes };
}

const planeLayout = (space, shapes) => ({
  xaxis: { title: { text: "ẋ at the apex (m/s)" }, range: space.xdot, fixedrange: true },
  yaxis: { title: { text: "y at the apex (m)" }, range: space.y, fixedrange: true },
  shapes, dragmode: false, hovermode: "closest" });

function drawControls(plan) {
  const k = plan.steps.map((_, i) => i + 1);
  const tr = (i, name, axis) => ({ type: "scatter", mode: "lines+markers", name, x: k, y: plan.steps.map((s) => s.control[i]), xaxis: "x", yaxis: axis });
  plot("controls-plot", [tr(0, "θ (rad)", "y"), tr(1, "P_c (N)", "y2"), tr(2, "P_r (N)", "y3")],
       { grid: { rows: 3, columns: 1, pattern: "coupled" }, xaxis: { title: { text: "step" }, dtick: 1 },
         yaxis: { title: { text: "θ" } }, yaxis2: { title: { text: "P_c" } }, yaxis3: { title: { text: "P_r" } }, height: 420 });
}

function drawTrials(id, execution, plan, space) {
  const { traces, shapes } = planTraces({ ...plan, tree: null }, plan.request.start, plan.request.goal, space);
  (execution.trials || []).forEach((t, i) => {
    const pts = []; for (const r of t.records) { pts.push(r.state); if (r.next_state) pts.push(r.next_state); }
    traces.push({ type: "scatter", mode: "lines+markers", name: `trial ${t.index} ${t.success ? "✓" : "✗"}`, showlegend: i < 8,
                  x: pts.map((p) => p[0]), y: pts.map((p) => p[1]), opacity: 0.6, marker: { size: 4, symbol: t.success ? "circle" : "x" },
                  line: { width: 1, color: t.success ? "#1e7b34" : "#b3261e" } });
  });
  plot(id, traces, planeLayout(space, shapes));
}

function drawV(id, execution) {
  const traces = (execution.trials || []).map((t, i) => ({ type: "scatter", mode: "lines+markers", showlegend: i < 8,
    name: `trial ${t.index} ${t.success ? "✓" : "✗"}`, x: t.records.map((_, k) => k + 1), y: t.records.map((r) => r.v_next),
    marker: { size: 4, symbol: t.success ? "circle" : "x" }, line: { width: 1, color: t.success ? "#1e7b34" : "#b3261e" }, opacity: 0.6 }));
  plot(id, traces, { xaxis: { title: { text: "step" } }, yaxis: { title: { text: "V(x_k+1; x_fixed)" }, type: "log" },
                     shapes: [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: 1, y1: 1, line: { dash: "dash", color: "#555" } }] });
}

function initPlan() {
  const d = pageData(), space = d.space, form = $("#plan-form"), exForm = $("#execute-form");
  let current = d.plan, onTerrain = d.terrain_plan;  // a plan on a terrain: drawn as its figure, executed on it
  if (onTerrain) exForm.hidden = false;
  // a terrain plan's page has no flat plane nor plan form: its figure and the execute form only
  if (form) {
    const pair = (a, b) => [Number(form.elements[a].value), Number(form.elements[b].value)];
    const redraw = () => {
      const { traces, shapes } = planTraces(current, pair("start_xdot", "start_y"), pair("goal_xdot", "goal_y"), space);
      plot("plane", traces, planeLayout(space, shapes));
    };
    const showPlan = (p) => {
      current = p;
      $("#plan-outcome").textContent = `Plan ${p.id}: ${p.status}${p.found ? `, ${p.n_steps} steps` : ""}, tree ${p.tree_size} nodes, ` +
        `${p.elapsed_ms.toFixed(1)} ms (${p.planner}, policy ${p.policy_id}). ${p.found ? "" : p.message}`;
      $("#plan-outcome").dataset.status = p.status;
      redraw();
      if (p.steps.length) drawControls(p);
      exForm.hidden = !p.found;
      // an sst plan of least energy was not made for pushes: say so beside it, and offer the margin
      $("#plan-advice").hidden = !(p.found && p.advice);
      $("#plan-advice [data-advice]").textContent = p.advice || "";
    };
    if (current) {
      const r = current.request;
      form.elements.start_xdot.value = r.start[0]; form.elements.start_y.value = r.start[1];
      form.elements.goal_xdot.value = r.goal[0]; form.elements.goal_y.value = r.goal[1];
      form.elements.planner.value = r.planner; form.elements.seed.value = r.seed; form.elements.max_nodes.value = r.max_nodes;
      showPlan(current);
    } else redraw();
    const plane = $("#plane");
    plane.addEventListener("click", (ev) => {
      // a click anywhere on the plane (Plotly's own click event fires on points only)
      const layout = plane._fullLayout, drag = plane.querySelector(".nsewdrag");
      if (!layout || !drag) return;
      const box = drag.getBoundingClientRect();
      if (ev.clientX < box.left || ev.clientX > box.right || ev.clientY < box.top || ev.clientY > box.bottom) return;
      const x = layout.xaxis.p2d(ev.clientX - box.left), y = layout.yaxis.p2d(ev.clientY - box.top);
      const which = form.elements.clicks.value;
      form.elements[`${which}_xdot`].value = x.toFixed(3);
      form.elements[`${which}_y`].value = y.toFixed(3);
      if (which === "start") form.elements.clicks.value = "goal";
      current = null; onTerrain = null; exForm.hidden = true;
      redraw();
    });
    for (const name of ["start_xdot", "start_y", "goal_xdot", "goal_y"]) form.elements[name].addEventListener("change", redraw);
    const planWith = async (body) => {
      setError(form, "");
      $("#plan-outcome").textContent = "planning…";
      const r = await api("POST", "/plan", { ...body, include_tree: true });
      if (!r.ok) { $("#plan-outcome").textContent = ""; return setError(form, errorText(r)); }
      onTerrain = null;
      showPlan(r.data);
      history.replaceState(null, "", `/ui/plan?plan_id=${r.data.id}`);
    };
    form.addEventListener("submit", (ev) => {
      ev.preventDefault();
      planWith({ robot: form.elements.robot.value, start: pair("start_xdot", "start_y"), goal: pair("goal_xdot", "goal_y"),
        planner: form.elements.planner.value, seed: num(form, "seed"), max_nodes: num(form, "max_nodes") });
    });
    // the same request as the plan shown, with rrt-robust's funnel rules (sst's margin)
    $("#plan-advice [data-plan-with-margin]").addEventListener("click", () => planWith({ ...current.request, margin: true }));
  }
  exForm.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    setError(exForm, "");
    const body = {};
    for (const k of ["push_sigma", "mass_factor", "stiffness_factor", "leg_factor", "trials", "seed"]) body[k] = num(exForm, k);
    body.controller = exForm.elements.controller.value; body.plant = exForm.elements.plant.value;
    $("#execution").hidden = false;
    $("#execution-outcome").textContent = "executing…";
    $("#execution-link").hidden = true;
    let r = await api("POST", `/plans/${(onTerrain || current).id}/executions`, body);
    if (r.status === 202) {  // a long execution runs as a job: follow its progress
      const job = r.data.id;
      for (;;) {
        await new Promise((ok) => setTimeout(ok, 1000));
        const j = await api("GET", `/jobs/${job}`);
        if (!j.ok) { r = j; break; }
        $("#execution-outcome").textContent = `job ${job}: ${j.data.status}, ${j.data.n_done} / ${j.data.n_total} trials`;
        if (j.data.status === "completed") { r = await api("GET", `/executions/${j.data.result.execution_id}`); break; }
        if (j.data.status === "failed" || j.data.status === "cancelled") { $("#execution-outcome").textContent += ` ${j.data.error || ""}`; return; }
      }
    }
    if (!r.ok) { $("#execution-outcome").textContent = ""; return setError(exForm, errorText(r)); }
    const e = r.data, s = e.summary;
    $("#execution-outcome").textContent = `Execution ${e.id} (${s.controller}, ${s.trials} trials): success rate ` +
      `${(100 * s.success_rate).toFixed(1)} % at the plan's end, ${(100 * s.success_after_hold_rate).toFixed(1)} % after holding.`;
    if (onTerrain) $("#execution-figure").src = `/executions/${e.id}/figure.png`;  // the trials over the terrain
    else { drawTrials("trials-plot", e, current, space); drawV("v-plot", e); }
    $("#animation").src = `/executions/${e.id}/animation.gif`;
    Object.assign($("#execution-link"), { href: `/ui/executions/${e.id}`, hidden: false });
  });
}

function initExecution() {
  const d = pageData();
  d.runs.forEach((run, i) => {
    if (run.terrain) return;  // drawn over its terrain by the server (its figure and animations)
    drawTrials(`trials-${i}`, run.execution, run.plan, d.space); drawV(`v-${i}`, run.execution);
  });
}

function initExecutions() {
  const form = $("#compare-form");
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const picked = $$("input[name=pick]:checked", form).map((c) => c.value);
    if (picked.length !== 2) return setError(form, `tick two executions (${picked.length} ticked)`);
    window.location.href = `/ui/compare?a=${picked[0]}&b=${picked[1]}`;
  });
}

// ------------------------------------------------------------------ planner benchmark
function initBenchmark() {
  const form = $("#benchmark-form");
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const planners = $$("input[name=planners]:checked", form).map((c) => c.value);
    setError(form, "running…");
    const r = await api("POST", "/benchmarks", { robot: form.elements.robot.value, planners, seeds: num(form, "seeds"),
                                                 max_nodes: num(form, "max_nodes") });
    if (!r.ok) return setError(form, errorText(r));
    window.location.href = `/ui/benchmark?benchmark_id=${r.data.id}`;
  });
  const rep = pageData();
  if (!rep.runs) return;
  for (const el of $$("[data-metric]")) {
    const m = el.dataset.metric;
    const traces = rep.planners.map((p) => {
      const runs = rep.runs.filter((r) => r.planner === p.planner && (m !== "n_steps" || r.found));
      return { type: "box", boxpoints: "all", jitter: 0.4, pointpos: 0, name: `${p.planner}<br>n=${p.runs}, failures=${p.failures}`,
               y: runs.map((r) => r[m]), text: runs.map((r) => `${r.scenario}, seed ${r.seed}: ${r.status}`), hoverinfo: "y+text" };
    });
    plot(el, traces, { yaxis: { title: { text: el.dataset.label }, type: m === "elapsed_ms" ? "log" : "linear" }, showlegend: false });
  }
}

const INIT = { jobs: initJobs, job: initJob, table: initTable, policies: initPolicies, plan: initPlan,
               execution: initExecution, executions: initExecutions, benchmark: initBenchmark };
document.addEventListener("DOMContentLoaded", () => {
  initCommon();
  const init = INIT[document.body.dataset.page];
  if (init) init();
});
