// The map drawn in SVG in world units (y up): bounds, obstacles and their inflation,
// start and goal with their headings, the best path, the exact shortest route, and the
// drawing tools.

import { gridExtent, gridImage, gridValues, occupiedPath } from "./grid.js";
import { PolygonTool } from "./polytool.js";

const NS = "http://www.w3.org/2000/svg";

function el(name, attrs = {}) {
  const node = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  return node;
}

export function pointsAttr(points) {
  return (points || []).map(([x, y]) => `${x},${y}`).join(" ");
}

const finite = (v) => typeof v === "number" && Number.isFinite(v);
const isPoint = (p) => Array.isArray(p) && p.length === 2 && p.every(finite);

/** A heading as the map gives it (radians), or null when it is free or not a number. */
function headingOf(map, kind) {
  const v = map && map[`${kind}_heading`];
  return finite(v) ? v : null;
}

function polygonOf(o) {
  return o && o.type === "polygon" && Array.isArray(o.points) && o.points.length >= 3
    && o.points.every(isPoint) ? o.points : null;
}

/** What a grid is drawn from, computed once per grid object: decoding a large one is slow. */
const gridLayers = new WeakMap();

function gridLayer(grid) {
  if (!gridLayers.has(grid)) {
    const values = gridValues(grid);
    const extent = gridExtent(grid);
    gridLayers.set(grid, values && extent
      ? { extent, href: gridImage(grid, values), outline: occupiedPath(grid, values) } : null);
  }
  return gridLayers.get(grid);
}

export class Scene {
  /** `onPick(kind, x, y, r)` is called for a click (start, goal) or a drawn disc, and
   * `onPick("polygon", points)` for a closed polygon. */
  constructor(svg, onPick) {
    this.svg = svg;
    this.onPick = onPick;
    this.world = svg.querySelector("#world");
    this.tool = null;
    this.size = 1;
    this.draft = null;
    this.aim = null;
    for (const id of ["bounds", "inflations", "grid-layer", "obstacles", "shortest-path",
      "best-path", "waypoint-marks", "turn-circles", "start-marker", "goal-marker",
      "start-heading-arrow", "goal-heading-arrow", "draft-disc", "draft-polygon"]) {
      this[id.replace(/-(\w)/g, (_, c) => c.toUpperCase())] = svg.querySelector(`#${id}`);
    }
    svg.addEventListener("pointerdown", (e) => this.down(e));
    svg.addEventListener("pointermove", (e) => this.move(e));
    svg.addEventListener("pointerup", (e) => this.up(e));
    svg.addEventListener("pointercancel", () => {
      this.clearDraft();
      this.aim = null;
      this.drawPoses();
    });
    this.polygon = new PolygonTool(this.draftPolygon, (points) => this.onPick("polygon", points));
    svg.addEventListener("dblclick", () => this.polygon.close());
    document.addEventListener("keydown", (e) => {
      if (e.key === "Escape") this.polygon.cancel();
    });
  }

  /** Draw a map (null: no map known; the view then fits the path). */
  setMap(map) {
    this.map = map;
    this.inflations.replaceChildren();
    this.obstacles.replaceChildren();
    const robot = map && finite(map.robot_radius) ? Math.max(0, map.robot_radius) : 0;
    const grid = map && map.grid && typeof map.grid === "object" ? gridLayer(map.grid) : null;
    const extent = this.drawBounds(map && map.bounds, grid);
    this.drawGrid(grid, robot);
    for (const o of (map && Array.isArray(map.obstacles) ? map.obstacles : [])) {
      const points = polygonOf(o);
      if (points) {
        // A stroke of width 2r with round joins round the filled polygon is exactly the
        // polygon grown by a disc of radius r: the planner's inflated region.
        this.inflations.append(el("polygon",
          { points: pointsAttr(points), "stroke-width": 2 * robot }));
        this.obstacles.append(el("polygon", { points: pointsAttr(points) }));
        continue;
      }
      if (!o || ![o.x, o.y, o.r].every(finite) || o.r <= 0) continue;
      this.inflations.append(el("circle", { cx: o.x, cy: o.y, r: o.r + robot }));
      this.obstacles.append(el("circle", { cx: o.x, cy: o.y, r: o.r }));
    }
    for (const [marker, p] of [[this.startMarker, map && map.start],
      [this.goalMarker, map && map.goal]]) {
      const ok = isPoint(p);
      marker.toggleAttribute("hidden", !ok);
      if (ok) {
        marker.setAttribute("cx", p[0]);
        marker.setAttribute("cy", p[1]);
        extent.push(p);
      }
    }
    this.fit(extent);
    this.drawPoses();
  }

  /** The start and goal headings as arrows, and with a turning radius the two circles of
   * the tightest turn either way at each posed end. */
  drawPoses() {
    const map = this.map;
    const radius = map && finite(map.min_turning_radius) ? map.min_turning_radius : 0;
    this.turnCircles.replaceChildren();
    for (const kind of ["start", "goal"]) {
      const p = map && map[kind];
      const heading = headingOf(map, kind);
      this.drawArrow(kind, isPoint(p) ? heading : null);
      if (!isPoint(p) || heading === null || radius <= 0) continue;
      // The centres lie a radius to the left and to the right of the heading.
      const [nx, ny] = [-Math.sin(heading) * radius, Math.cos(heading) * radius];
      for (const side of [1, -1]) {
        this.turnCircles.append(el("circle", {
          cx: p[0] + side * nx, cy: p[1] + side * ny, r: radius, "data-end": kind }));
      }
    }
  }

  /** One end's arrow from its marker along `heading` (radians; null hides it). Its length
   * is a fixed share of the map, so that it reads the same on any map. */
  drawArrow(kind, heading) {
    const arrow = kind === "start" ? this.startHeadingArrow : this.goalHeadingArrow;
    const p = this.map && this.map[kind];
    const show = heading !== null && isPoint(p);
    arrow.toggleAttribute("hidden", !show);
    if (!show) {
      arrow.removeAttribute("data-heading");
      return;
    }
    const [ux, uy] = [Math.cos(heading), Math.sin(heading)];
    const [length, head, half] = [0.07 * this.size, 0.025 * this.size, 0.012 * this.size];
    const at = (along, across) => [p[0] + along * ux - across * uy, p[1] + along * uy + across * ux];
    const [x2, y2] = at(length - head, 0);
    const line = arrow.querySelector("line");
    for (const [k, v] of Object.entries({ x1: p[0], y1: p[1], x2, y2 })) line.setAttribute(k, v);
    arrow.querySelector("polygon").setAttribute("points",
      pointsAttr([at(length, 0), at(length - head, half), at(length - head, -half)]));
    arrow.dataset.heading = heading;
  }

  /** The bounds rectangle, or the grid's extent when the map gives no bounds; its corners. */
  drawBounds(b, grid) {
    let box = null;
    if (b && [b.x_min, b.x_max, b.y_min, b.y_max].every(finite)) {
      box = [b.x_min, b.y_min, b.x_max, b.y_max];
    } else if (!b && grid) {
      box = grid.extent;
    }
    this.bounds.dataset.from = box ? (b ? "bounds" : "grid") : "";
    if (!box) {
      this.bounds.setAttribute("width", 0);
      return [];
    }
    const [x0, y0, x1, y1] = box;
    this.bounds.setAttribute("x", Math.min(x0, x1));
    this.bounds.setAttribute("y", Math.min(y0, y1));
    this.bounds.setAttribute("width", Math.abs(x1 - x0));
    this.bounds.setAttribute("height", Math.abs(y1 - y0));
    return [[x0, y0], [x1, y1]];
  }

  drawGrid(grid, robot) {
    this.gridLayer.toggleAttribute("hidden", !grid);
    if (!grid) {
      this.gridLayer.removeAttribute("href");
      return;
    }
    const [x0, y0, x1, y1] = grid.extent;
    for (const [k, v] of Object.entries({ x: x0, y: y0, width: x1 - x0, height: y1 - y0,
      href: grid.href })) this.gridLayer.setAttribute(k, v);
    // A grid with too many separate runs to outline shows its cells without the inflation.
    if (grid.outline && robot > 0) {
      this.inflations.append(el("path",
        { d: grid.outline, "stroke-width": 2 * robot, class: "grid-inflation" }));
    }
  }

  fit(extent) {
    let [x0, y0, x1, y1] = [0, 0, 100, 100];
    if (extent.length) {
      x0 = Math.min(...extent.map((p) => p[0]));
      x1 = Math.max(...extent.map((p) => p[0]));
      y0 = Math.min(...extent.map((p) => p[1]));
      y1 = Math.max(...extent.map((p) => p[1]));
    }
    const size = Math.max(x1 - x0, y1 - y0) || 1;
    const pad = 0.04 * size;
    this.size = size;
    // The world group flips y, so world y in [y0, y1] is drawn at [-y1, -y0].
    this.svg.setAttribute("viewBox",
      `${x0 - pad} ${-y1 - pad} ${x1 - x0 + 2 * pad} ${y1 - y0 + 2 * pad}`);
    const mark = 0.012 * size;
    this.startMarker.setAttribute("r", mark);
    this.goalMarker.setAttribute("r", mark);
    this.world.style.setProperty("--mark", mark);
  }

  setPath(points) {
    this.bestPath.setAttribute("points", pointsAttr(points));
    if (!this.map && points && points.length) this.fit(points);
  }

  setShortest(points) {
    this.shortestPath.setAttribute("points", pointsAttr(points));
  }

  setWaypoints(points) {
    const r = 0.008 * this.size;
    this.waypointMarks.replaceChildren(
      ...(points || []).map(([x, y]) => el("circle", { cx: x, cy: y, r })));
  }

  clearRun() {
    this.setPath([]);
    this.setShortest(null);
    this.setWaypoints([]);
  }

  /** Drawing: "start", "goal", "obstacle", "polygon", or null (looking only). */
  setTool(tool) {
    this.tool = tool;
    this.polygon.cancel();
    this.svg.classList.toggle("drawing", Boolean(tool));
  }

  toWorld(event) {
    const p = new DOMPoint(event.clientX, event.clientY).matrixTransform(
      this.world.getScreenCTM().inverse());
    return [p.x, p.y];
  }

  down(event) {
    if (!this.tool || event.button !== 0) return;
    const [x, y] = this.toWorld(event);
    if (this.tool === "start_heading" || this.tool === "goal_heading") {
      const kind = this.tool.replace("_heading", "");
      if (!isPoint(this.map && this.map[kind])) return;  // nothing to aim from
      this.svg.setPointerCapture(event.pointerId);
      this.aim = { kind, heading: null };
      this.aimAt(x, y);
      return;
    }
    if (this.tool === "polygon") {
      this.polygon.add([x, y], Math.abs(this.world.getScreenCTM().a));
      return;
    }
    if (this.tool !== "obstacle") {
      this.onPick(this.tool, x, y);
      return;
    }
    this.svg.setPointerCapture(event.pointerId);
    this.draft = { x, y, r: 0 };
    this.showDraft();
  }

  move(event) {
    if (this.tool === "polygon") this.polygon.hover(this.toWorld(event));
    if (this.aim) this.aimAt(...this.toWorld(event));
    if (!this.draft) return;
    const [x, y] = this.toWorld(event);
    this.draft.r = Math.hypot(x - this.draft.x, y - this.draft.y);
    this.showDraft();
  }

  up(event) {
    if (this.aim) {
      this.aimAt(...this.toWorld(event));
      const { kind, heading } = this.aim;
      this.aim = null;
      if (heading === null) this.drawPoses();
      else this.onPick(`${kind}_heading`, heading);
      return;
    }
    if (!this.draft) return;
    this.move(event);
    const { x, y } = this.draft;
    // A click without a drag places a disc of a size that suits the map.
    const r = this.draft.r > 0.005 * this.size ? this.draft.r : 0.04 * this.size;
    this.clearDraft();
    this.onPick("obstacle", x, y, r);
  }

  /** Aim the heading being dragged at world point (x, y), in whole degrees: a drag is for a
   * quick direction, the field for an exact one. */
  aimAt(x, y) {
    const [px, py] = this.map[this.aim.kind];
    // On the marker itself there is no direction yet.
    if (Math.hypot(x - px, y - py) < 0.005 * this.size) return;
    const degrees = Math.round(Math.atan2(y - py, x - px) * 180 / Math.PI);
    this.aim.heading = degrees * Math.PI / 180;
    this.drawArrow(this.aim.kind, this.aim.heading);
  }

  showDraft() {
    this.draftDisc.toggleAttribute("hidden", false);
    this.draftDisc.setAttribute("cx", this.draft.x);
    this.draftDisc.setAttribute("cy", this.draft.y);
    this.draftDisc.setAttribute("r", this.draft.r);
  }

  clearDraft() {
    this.draft = null;
    this.draftDisc.toggleAttribute("hidden", true);
  }
}
