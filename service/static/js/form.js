// The planner form, built from GET /v1/algorithms so that it never drifts from the API.

// Where a setting is shown; any setting not named here lands under "More settings".
const GROUPS = {
  run: ["population", "iterations", "stall_iterations", "stall_tolerance", "seed", "nodes"],
  objective: ["penalty", "penalty_weight", "smoothness_weight", "safety_weight", "safety_margin"],
};
const LIMITS = { population: "max_population", iterations: "max_iterations", nodes: "max_nodes",
  samples_per_segment: "max_samples_per_segment" };

function label(name) {
  return name.replace(/_/g, " ").replace(/^./, (c) => c.toUpperCase());
}

function select(id, options, value) {
  const node = document.createElement("select");
  node.id = id;
  for (const [v, text] of options) node.append(new Option(text, v, false, v === value));
  return node;
}

function fieldFor(info, limits) {
  const id = `setting-${info.name}`;
  const numeric = info.minimum !== null && info.minimum !== undefined;
  let input;
  if (info.choices && !numeric) {
    const options = info.choices.map((c) => [c, c]);
    if (info.default === null) options.unshift(["", "(default)"]);
    input = select(id, options, info.default ?? "");
  } else {
    input = document.createElement("input");
    input.id = id;
    // A number that may also be a word ("auto") is typed as text.
    input.type = info.choices ? "text" : "number";
    if (!info.choices) {
      input.step = "any";
      input.min = info.minimum;
      const cap = limits[LIMITS[info.name]];
      const max = [info.maximum, cap].filter((v) => v !== null && v !== undefined);
      if (max.length) input.max = Math.min(...max);
    }
    input.placeholder = info.choices ? info.choices.join(" or ") + " or a number"
      : info.default === null ? "none" : "";
    input.defaultValue = info.default ?? "";
  }
  input.name = info.name;
  const wrap = document.createElement("div");
  wrap.className = "field";
  const lab = document.createElement("label");
  lab.htmlFor = id;
  lab.textContent = label(info.name);
  if (info.description) lab.title = info.description;
  wrap.append(lab, input);
  return wrap;
}

export class PlannerForm {
  constructor(root, catalog) {
    this.catalog = catalog;
    this.inputs = {};
    const algo = root.querySelector("#algorithm");
    const search = root.querySelector("#search");
    algo.replaceChildren(...catalog.algorithms.map((a) => new Option(a, a)));
    search.replaceChildren(...catalog.searches.map((s) => new Option(s, s)));
    this.algorithm = algo;
    this.search = search;
    const places = {
      run: root.querySelector("#settings-run"),
      objective: root.querySelector("#settings-objective"),
      more: root.querySelector("#settings-more"),
    };
    for (const info of catalog.settings) {
      const group = Object.keys(GROUPS).find((g) => GROUPS[g].includes(info.name)) || "more";
      const field = fieldFor(info, catalog.limits);
      places[group].append(field);
      this.inputs[info.name] = { info, input: field.querySelector("input, select") };
    }
    this.reset();
  }

  reset() {
    this.extra = {};
    for (const node of [this.algorithm, this.search]) {
      for (const option of [...node.options]) if (option.dataset.foreign) option.remove();
    }
    this.algorithm.value = this.catalog.algorithms[0];
    this.search.value = this.catalog.searches[0];
    for (const { info, input } of Object.values(this.inputs)) input.value = info.default ?? "";
  }

  /** Show a request's planner choices (absent settings show their defaults). */
  load(request) {
    this.reset();
    for (const [node, value] of [[this.algorithm, request.algorithm],
      [this.search, request.search]]) {
      if (value === undefined) continue;
      const text = typeof value === "string" ? value : JSON.stringify(value);
      if (![...node.options].some((o) => o.value === text)) {
        // Not one the service offers: keep it, marked, so that the service's answer shows.
        const option = new Option(`${text} (not offered)`, text);
        option.dataset.foreign = "1";
        node.append(option);
      }
      node.value = text;
    }
    const given = request.settings;
    // Anything that is not a settings object, or names no setting, is sent on as it came,
    // so that the service says what is wrong with it.
    if (given !== undefined && (given === null || typeof given !== "object")) {
      this.extra = given;
      return;
    }
    for (const [name, value] of Object.entries(given || {})) {
      if (this.inputs[name]) this.inputs[name].input.value = value === null ? "" : String(value);
      else this.extra[name] = value;
    }
  }

  /** The planner part of a request; empty fields are left to the service's defaults. */
  read() {
    const settings = {};
    for (const [name, { info, input }] of Object.entries(this.inputs)) {
      const raw = input.value.trim();
      if (raw === "") continue;
      if (info.choices && info.choices.includes(raw)) settings[name] = raw;
      else if (/^\d+$/.test(raw) && !Number.isSafeInteger(Number(raw))) settings[name] = BigInt(raw);
      else if (!Number.isNaN(Number(raw))) settings[name] = Number(raw);
      else settings[name] = raw;  // the service says what is wrong with it
    }
    const all = typeof this.extra === "object" && this.extra !== null
      ? { ...this.extra, ...settings } : this.extra;
    return { algorithm: this.algorithm.value, search: this.search.value, settings: all };
  }
}
