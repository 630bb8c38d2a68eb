// The polygon tool: each click adds a vertex, a double-click closes the polygon, Escape drops it.

// A click this close (in screen pixels) to the last vertex adds none: the second click of
// a double-click lands where the first one did.
const SAME_POINT_PX = 5;

export class PolygonTool {
  /** `draft` is the SVG polyline that shows the polygon being drawn; `onClose(points)`. */
  constructor(draft, onClose) {
    this.draft = draft;
    this.onClose = onClose;
    this.points = [];
    this.pointer = null;
  }

  get active() {
    return this.points.length > 0;
  }

  /** A click at world point p; `pxPerUnit` is the view's scale, to tell repeated clicks. */
  add(p, pxPerUnit) {
    const last = this.points[this.points.length - 1];
    if (last && Math.hypot(p[0] - last[0], p[1] - last[1]) * pxPerUnit < SAME_POINT_PX) return;
    this.points.push(p);
    this.show();
  }

  hover(p) {
    if (!this.active) return;
    this.pointer = p;
    this.show();
  }

  /** Close the polygon: with fewer than three vertices there is none, and nothing is added. */
  close() {
    const points = this.points;
    this.cancel();
    if (points.length >= 3) this.onClose(points);
  }

  cancel() {
    this.points = [];
    this.pointer = null;
    this.show();
  }

  show() {
    const shown = this.pointer ? [...this.points, this.pointer] : this.points;
    this.draft.toggleAttribute("hidden", !this.active);
    this.draft.setAttribute("points", shown.map(([x, y]) => `${x},${y}`).join(" "));
  }
}
