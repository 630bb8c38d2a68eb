// The convergence chart: best length against iteration, redrawn as progress arrives.

const NS = "http://www.w3.org/2000/svg";
const W = 300;
const H = 160;
const M = { left: 46, right: 8, top: 8, bottom: 22 };

function line(x1, y1, x2, y2) {
  const node = document.createElementNS(NS, "line");
  for (const [k, v] of Object.entries({ x1, y1, x2, y2 })) node.setAttribute(k, v);
  node.setAttribute("class", "axis");
  return node;
}

function text(x, y, content, anchor) {
  const node = document.createElementNS(NS, "text");
  node.setAttribute("x", x);
  node.setAttribute("y", y);
  node.setAttribute("text-anchor", anchor);
  node.textContent = content;
  return node;
}

export class Chart {
  constructor(svg) {
    this.svg = svg;
    svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    this.line = svg.querySelector("#convergence-line");
    this.labels = svg.querySelector("#convergence-labels");
    this.clear();
  }

  clear() {
    this.points = [];
    this.total = 1;
    this.draw();
  }

  add(iteration, iterations, length) {
    if (!Number.isFinite(length)) return;
    this.total = Math.max(iterations || 1, iteration, 1);
    const last = this.points[this.points.length - 1];
    if (last && last[0] === iteration) last[1] = length;
    else this.points.push([iteration, length]);
    this.draw();
  }

  draw() {
    const ys = this.points.map((p) => p[1]);
    const lo = ys.length ? Math.min(...ys) : 0;
    const hi = ys.length ? Math.max(...ys) : 1;
    const span = hi - lo || Math.abs(hi) * 0.01 || 1;
    const sx = (i) => M.left + (i / this.total) * (W - M.left - M.right);
    const sy = (v) => H - M.bottom - ((v - lo) / span) * (H - M.top - M.bottom);
    this.line.setAttribute("points",
      this.points.map(([i, v]) => `${sx(i).toFixed(1)},${sy(v).toFixed(1)}`).join(" "));
    this.labels.replaceChildren(
      line(M.left, H - M.bottom, W - M.right, H - M.bottom),
      line(M.left, M.top, M.left, H - M.bottom),
      text(M.left - 4, M.top + 8, ys.length ? hi.toPrecision(5) : "", "end"),
      text(M.left - 4, H - M.bottom, ys.length ? lo.toPrecision(5) : "", "end"),
      text(M.left, H - 6, "0", "start"),
      text(W - M.right, H - 6, `${this.total} iterations`, "end"),
    );
  }
}
