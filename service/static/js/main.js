// The page's wiring: load or draw a map, run a job, follow its stream, show the result.

import {
  ApiError, apiKey, getJson, jobEvents, parseJson, postJson, remove, setApiKey, toJson,
} from "./api.js";
import { Chart } from "./chart.js";
import { PlannerForm } from "./form.js";
import { Scene } from "./scene.js";

const $ = (id) => document.getElementById(id);
const ENDED = new Set(["succeeded", "failed", "cancelled"]);

const state = { map: null, form: null, job: null, abort: null, extra: {} };
const REQUEST_KEYS = new Set(["map", "algorithm", "search", "settings", "progress_path"]);
const chart = new Chart($("chart"));
const scene = new Scene($("scene"), pick);

function blankMap() {
  return {
    bounds: { x_min: 0, x_max: 100, y_min: 0, y_max: 100 },
    start: [10, 10], goal: [90, 90], obstacles: [], robot_radius: 0.5,
  };
}

// -- messages ------------------------------------------------------------------------
function showError(err) {
  const box = $("error");
  const p = err instanceof ApiError ? err.problem
    : { title: "Error", code: "PAGE", detail: String(err.message || err) };
  const where = (p.errors || []).map((e) => `${e.loc.join(".")}: ${e.msg}`);
  box.replaceChildren();
  const head = document.createElement("strong");
  head.textContent = `${p.title}${p.status ? ` (${p.status}` : ""}${p.code ? ` ${p.code}` : ""}${p.status ? ")" : ""}: `;
  const detail = document.createElement("span");
  detail.className = "detail";
  detail.textContent = p.detail;
  box.append(head, detail);
  if (where.length > 1) {
    const list = document.createElement("ul");
    list.append(...where.map((w) => Object.assign(document.createElement("li"), { textContent: w })));
    box.append(list);
  }
  box.hidden = false;
}

function clearError() {
  $("error").hidden = true;
  $("error").replaceChildren();
}

function setStatus(status, detail = "") {
  $("status").textContent = status;
  $("status").dataset.status = status;
  $("status-detail").textContent = detail;
}

// -- the map -------------------------------------------------------------------------
function setMap(map) {
  state.map = map;
  scene.setMap(map);
  const b = map.bounds || {};
  const values = {
    x_min: b.x_min, x_max: b.x_max, y_min: b.y_min, y_max: b.y_max,
    start_x: map.start?.[0], start_y: map.start?.[1], goal_x: map.goal?.[0], goal_y: map.goal?.[1],
    robot_radius: map.robot_radius, min_turning_radius: map.min_turning_radius,
    start_heading: toDegrees(map.start_heading), goal_heading: toDegrees(map.goal_heading),
  };
  for (const [id, v] of Object.entries(values)) $(id).value = v ?? "";
  const list = $("obstacle-list");
  const obstacles = Array.isArray(map.obstacles) ? map.obstacles : [];
  $("obstacle-count").textContent = obstacles.length;
  list.replaceChildren(...obstacles.map((o, i) => {
    const item = document.createElement("li");
    const button = document.createElement("button");
    button.type = "button";
    button.textContent = "remove";
    button.setAttribute("aria-label", `remove obstacle ${i + 1}`);
    button.addEventListener("click", () => {
      map.obstacles.splice(i, 1);
      setMap(map);
    });
    item.append(`${describe(o)} `, button);
    return item;
  }));
  const grid = map.grid && typeof map.grid === "object" ? map.grid : null;
  $("grid-info").hidden = !grid;
  $("grid-info").textContent = grid ? `Occupancy grid ${grid.width} × ${grid.height} cells of `
    + `${grid.resolution} m, origin (${grid.origin?.join(", ")})` : "";
}

function describe(o) {
  if (o?.type === "polygon") {
    const n = Array.isArray(o.points) ? o.points.length : 0;
    const first = n ? o.points[0] : [];
    return `polygon of ${n} vertices from (${first[0]}, ${first[1]})`;
  }
  return `(${o?.x}, ${o?.y}) r ${o?.r}`;
}

// The request's headings are radians; people read and type degrees.
function toDegrees(radians) {
  return typeof radians === "number" && Number.isFinite(radians)
    ? Number((radians * 180 / Math.PI).toFixed(4)) : null;
}

const POSE_FIELDS = ["start_heading", "goal_heading", "min_turning_radius"];

/** One pose field typed into: only its own key of the map changes, so that a loaded
 * request's other values (a heading of 1.5707963, say) go back out exactly as they came.
 * An empty field leaves the key out: a free heading, no turning radius. */
function poseFromField(id) {
  const map = state.map || blankMap();
  const value = readNumber(id);
  if (value === null || Number.isNaN(value)) delete map[id];
  else map[id] = id === "min_turning_radius" ? value : value * Math.PI / 180;
  state.map = map;
  scene.setMap(map);
}

function readNumber(id) {
  const raw = $(id).value.trim();
  return raw === "" ? null : Number(raw);
}

function mapFromFields() {
  const map = state.map || blankMap();
  const bounds = { x_min: readNumber("x_min"), x_max: readNumber("x_max"),
    y_min: readNumber("y_min"), y_max: readNumber("y_max") };
  // A grid map may leave its bounds out (they are then the grid's extent): keep them out.
  if (Object.values(bounds).every((v) => v === null) && map.grid) delete map.bounds;
  else map.bounds = bounds;
  map.start = [readNumber("start_x"), readNumber("start_y")];
  map.goal = [readNumber("goal_x"), readNumber("goal_y")];
  map.robot_radius = readNumber("robot_radius") ?? 0;
  setMap(map);
}

const NEXT_TOOL = { start: "goal", goal: "obstacle", obstacle: "obstacle", polygon: "polygon",
  start_heading: "goal_heading", goal_heading: "" };

/** A click on the map: (kind, x, y) for start or goal, (kind, x, y, r) for a disc,
 * ("polygon", points) for a closed polygon, or ("start_heading" or "goal_heading",
 * radians) for a heading aimed by a drag. */
function pick(kind, x, y, r) {
  const map = state.map || blankMap();
  const round = (v) => Math.round(v * 1000) / 1000;
  if (kind.endsWith("_heading")) {
    map[kind] = x;
  } else if (kind === "polygon") {
    if (!Array.isArray(map.obstacles)) map.obstacles = [];
    map.obstacles.push({ type: "polygon", points: x.map((p) => p.map(round)) });
  } else if (kind === "obstacle") {
    if (!Array.isArray(map.obstacles)) map.obstacles = [];
    map.obstacles.push({ x: round(x), y: round(y), r: round(r) });
  } else {
    map[kind] = [round(x), round(y)];
  }
  setMap(map);
  chooseTool(NEXT_TOOL[kind]);
}

function chooseTool(tool) {
  for (const radio of document.querySelectorAll("input[name=tool]")) {
    radio.checked = radio.value === tool;
  }
  scene.setTool(tool || null);
}

function currentRequest() {
  return { ...state.extra, map: state.map, ...state.form.read() };
}

/** Show a pasted, uploaded or shipped document: a whole request or a map alone. */
function loadDocument(doc) {
  if (!doc || typeof doc !== "object" || Array.isArray(doc)) {
    throw new Error("the JSON must be an object: a map, or a request with a \"map\"");
  }
  const request = "map" in doc ? doc : { map: doc };
  if (!request.map || typeof request.map !== "object") throw new Error("\"map\" must be an object");
  setMap(request.map);
  // Keys the page has no control for go to the service as they are: it names the wrong ones.
  state.extra = Object.fromEntries(Object.entries(request).filter(([k]) => !REQUEST_KEYS.has(k)));
  if ("map" in doc) state.form.load(request);
  scene.clearRun();
  chart.clear();
  showResult(null);
}

async function loadExample(name) {
  const response = await fetch(`/static/examples/${encodeURIComponent(name)}.json`);
  if (!response.ok) throw new Error(`there is no example map named "${name}"`);
  loadDocument(parseJson(await response.text()));
  $("example").value = name;
}

function exportJson() {
  const text = toJson(currentRequest(), 1);
  $("json").value = text;
  const link = document.createElement("a");
  link.href = URL.createObjectURL(new Blob([text], { type: "application/json" }));
  link.download = "plan-request.json";
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
}

// -- a job ---------------------------------------------------------------------------
const fmt = (v, digits = 4) => (v === null || v === undefined ? "–"
  : typeof v === "number" ? String(Number(v.toFixed(digits))) : String(v));

/** The status ("exact", "lower_bound", ...) and the bounds the length is measured against. */
function optimalityLine(o) {
  const known = (v) => v !== null && v !== undefined;
  const bounds = [];
  if (known(o.lower_bound)) bounds.push(`lower bound ${fmt(o.lower_bound)}`);
  if (known(o.dubins_length)) bounds.push(`Dubins ${fmt(o.dubins_length)}`);
  return `${o.status ?? "–"}${bounds.length ? ` (${bounds.join(", ")})` : ""}`;
}

/** The curvature bound's verdict; the service's violations have the last word, and a
 * result without them (an older service) is judged here with the contract's tolerance. */
function curvatureVerdict(m, violations) {
  const bound = m.curvature_bound;
  if (bound === null || bound === undefined) {
    return { verdict: "none", text: "none (turns on the spot)" };
  }
  const over = violations.find((v) => v.constraint === "curvature");
  const exceeded = Boolean(over) || m.max_curvature > bound * (1 + 1e-3);
  const head = `${fmt(bound)}${bound > 0 ? ` (turning radius ${fmt(1 / bound)})` : ""}`;
  if (!exceeded) return { verdict: "within", text: `${head}: within` };
  const by = over ? over.amount : m.max_curvature - bound;
  return { verdict: "exceeded", text: `${head}: exceeded by ${fmt(by)}` };
}

const UNITS = { collision: "", bounds: "", curvature: " per unit", start_heading: " rad",
  goal_heading: " rad" };

function violationItem(v) {
  const item = document.createElement("li");
  item.dataset.constraint = v.constraint;
  const name = document.createElement("strong");
  name.textContent = v.constraint;
  const degrees = v.constraint?.endsWith("_heading") ? ` (${fmt(toDegrees(v.amount), 2)}°)` : "";
  item.append(name, ` by ${fmt(v.amount)}${UNITS[v.constraint] ?? ""}${degrees}`,
    v.detail ? `: ${v.detail}` : "");
  return item;
}

function showResult(result) {
  const r = result || {};
  const o = r.optimality || {};
  const m = r.metrics || {};
  const violations = Array.isArray(r.violations) ? r.violations : [];
  $("length").textContent = result ? fmt(r.length) : "";
  $("shortest").textContent = result ? fmt(o.shortest_length) : "";
  $("optimality").textContent = result ? optimalityLine(o) : "";
  $("optimality").title = result && o.detail ? o.detail : "";
  $("ratio").textContent = result ? fmt(o.length_ratio) : "";
  $("feasible").textContent = result ? (r.feasible ? "yes" : "no") : "";
  const listed = Boolean(result) && !r.feasible && violations.length > 0;
  $("violations-label").hidden = !listed;
  $("violations-cell").hidden = !listed;
  $("violations").replaceChildren(...(listed ? violations.map(violationItem) : []));
  $("clearance").textContent = result ? fmt(m.min_clearance) : "";
  $("curvature").textContent = result ? fmt(m.max_curvature) : "";
  const verdict = result ? curvatureVerdict(m, violations) : { verdict: "", text: "" };
  $("curvature-bound").textContent = verdict.text;
  $("curvature-bound").dataset.verdict = verdict.verdict;
  $("time").textContent = result
    ? `${fmt(r.timing?.total_s, 3)} s (optimiser ${fmt(r.timing?.optimize_s, 3)} s)` : "";
  $("seed").textContent = result ? fmt(r.seed) : "";
  const waypoints = r.waypoints || [];
  $("waypoint-count").textContent = waypoints.length;
  $("waypoints").replaceChildren(...waypoints.map(([x, y]) => Object.assign(
    document.createElement("li"), { textContent: `(${fmt(x, 3)}, ${fmt(y, 3)})` })));
  if (!result) return;
  scene.setPath(r.path);
  scene.setWaypoints(r.waypoints);
  scene.setShortest(o.path || null);
}

function onProgress(p, replaying) {
  setStatus(replaying ? "replaying" : "running", `iteration ${p.iteration} of ${p.iterations}, best length ` +
    `${fmt(p.best_length)}${p.feasible ? "" : " (not yet collision-free)"}`);
  chart.add(p.iteration, p.iterations, p.best_length);
  if (p.path) scene.setPath(p.path);
}

function running(on) {
  $("run").disabled = on || !state.form;
  $("cancel").disabled = !on;
}

async function follow(job) {
  state.job = job.id;
  state.abort?.abort();
  const abort = new AbortController();
  state.abort = abort;
  $("job-label").hidden = false;
  $("job-link").textContent = job.id;
  $("job-link").href = `/?job=${encodeURIComponent(job.id)}`;
  // A finished job's history is replayed first; its status shows once all of it is drawn.
  const replaying = ENDED.has(job.status);
  setStatus(replaying ? "replaying" : job.status);
  running(!replaying);
  // A cancelled or failed job's status is shown once its record (with the best path so
  // far) has been drawn, so that #status never runs ahead of the picture.
  let ending = null;
  const endingStatus = () => (ending.code === "CANCELLED" ? "cancelled" : "failed");
  try {
    for await (const event of jobEvents(job.id, abort.signal)) {
      if (state.job !== job.id) return;
      if (event.event === "progress") onProgress(event.data, replaying);
      else if (event.event === "result") {
        showResult(event.data);
        setStatus("succeeded");
      } else if (event.event === "error") {
        ending = event.data;
        if (ending.code !== "CANCELLED") showError(new ApiError(ending));
      }
    }
    if (state.job !== job.id) return;
    // The job's own record has the final word on its status, and a cancelled job's best
    // path so far, which the stream's error event does not carry.
    const final = await getJson(`/v1/jobs/${encodeURIComponent(job.id)}`);
    if (state.job !== job.id) return;
    if (final.result) showResult(final.result);
    setStatus(final.status, ending ? ending.detail : "");
  } catch (err) {
    if (abort.signal.aborted) return;
    showError(err);
    if (ending) setStatus(endingStatus(), ending.detail);
  } finally {
    if (state.job === job.id) running(false);
  }
}

async function run() {
  clearError();
  if (!state.map) {
    showError(new Error("there is no map: choose an example, paste one or draw one"));
    return;
  }
  const request = { ...currentRequest(), progress_path: true };
  running(true);
  scene.clearRun();
  chart.clear();
  showResult(null);
  let job;
  try {
    job = await postJson("/v1/jobs", request);
  } catch (err) {
    showError(err);
    running(false);
    return;
  }
  history.replaceState(null, "", `/?job=${encodeURIComponent(job.id)}`);
  await follow(job);
}

async function cancel() {
  if (!state.job) return;
  try {
    await remove(`/v1/jobs/${encodeURIComponent(state.job)}`);
  } catch (err) {
    showError(err);
  }
}

async function replay(jobId) {
  const job = await getJson(`/v1/jobs/${encodeURIComponent(jobId)}`);
  // The job carries its own request, so a link shows the same map in any browser.
  loadDocument(job.request);
  scene.clearRun();
  chart.clear();
  await follow(job);
}

// -- start ---------------------------------------------------------------------------
function wire() {
  $("run").addEventListener("click", run);
  $("cancel").addEventListener("click", cancel);
  $("new-map").addEventListener("click", () => {
    clearError();
    loadDocument(blankMap());
    state.map.start = null;
    state.map.goal = null;
    setMap(state.map);
    $("example").value = "";
    chooseTool("start");
  });
  $("export").addEventListener("click", exportJson);
  $("load-json").addEventListener("click", () => {
    clearError();
    try {
      loadDocument(parseJson($("json").value));
      $("example").value = "";
    } catch (err) {
      showError(new Error(`could not load the JSON: ${err.message}`));
    }
  });
  $("upload").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    if (!file) return;
    $("json").value = await file.text();
    $("load-json").click();
  });
  $("example").addEventListener("change", async (e) => {
    clearError();
    if (!e.target.value) return;
    try {
      await loadExample(e.target.value);
    } catch (err) {
      showError(err);
    }
  });
  for (const id of ["x_min", "x_max", "y_min", "y_max", "start_x", "start_y", "goal_x",
    "goal_y", "robot_radius"]) {
    $(id).addEventListener("change", mapFromFields);
  }
  for (const id of POSE_FIELDS) {
    // While typing only the drawing follows; on change the fields show the map again.
    $(id).addEventListener("input", () => poseFromField(id));
    $(id).addEventListener("change", () => setMap(state.map));
  }
  for (const radio of document.querySelectorAll("input[name=tool]")) {
    radio.addEventListener("change", () => chooseTool(radio.value));
  }
  $("add-obstacle").addEventListener("click", () => {
    const [x, y, r] = ["new-x", "new-y", "new-r"].map(readNumber);
    const map = state.map || blankMap();
    if (!Array.isArray(map.obstacles)) map.obstacles = [];
    map.obstacles.push({ x, y, r });
    setMap(map);
  });
  $("api-key").value = apiKey();
  $("api-key").addEventListener("change", (e) => {
    setApiKey(e.target.value.trim());
    // Without a key the catalog may have been refused: try again with this one.
    if (!state.form) boot();
  });
}

async function boot() {
  clearError();
  const params = new URLSearchParams(location.search);
  try {
    const [catalog, examples] = await Promise.all([
      getJson("/v1/algorithms"),
      getJson("/static/examples.json"),
    ]);
    state.form = new PlannerForm($("planner"), catalog);
    $("example").append(...examples.examples.map((name) => new Option(name, name)));
    running(false);
    if (params.get("job")) {
      await replay(params.get("job"));
      return;
    }
    await loadExample(params.get("example") || "warehouse");
    if (params.get("run") === "1") await run();
  } catch (err) {
    showError(err);
  }
}

wire();
setMap(blankMap());
boot();
