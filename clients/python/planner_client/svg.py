"""Draw a map, its obstacles and a planned path as a standalone SVG."""

from __future__ import annotations

import base64
import math
import re
from collections.abc import Callable
from xml.sax.saxutils import quoteattr

# A grid cell's class, by its value as a signed byte: u unknown, o occupied, f free.
RUN = re.compile(rb"o+|u+")


def grid_extent(grid: dict) -> dict:
    """The bounds a grid covers (a map without bounds has these)."""
    (ox, oy), res = grid["origin"], grid["resolution"]
    return {"x_min": ox, "x_max": ox + grid["width"] * res,
            "y_min": oy, "y_max": oy + grid["height"] * res}


def grid_rows(grid: dict) -> list[bytes]:
    """Each row of the grid (row 0 the bottom) as one byte per cell: o, u or f."""
    data = grid["data"]
    raw = base64.b64decode(data) if isinstance(data, str) else bytes(v & 0xFF for v in data)
    thresh = grid.get("occupied_thresh", 65)
    table = bytes(ord("u") if b >= 128 else ord("o") if b >= thresh else ord("f")
                  for b in range(256))
    classes, width = raw.translate(table), grid["width"]
    return [classes[i * width:(i + 1) * width] for i in range(grid["height"])]


def _grid_parts(grid: dict, flip: Callable[[float, float], str]) -> list[str]:
    """Occupied and unknown cells as rectangles, one per run of a row, so that a 1000 x
    1000 map stays a few thousand elements."""
    (ox, oy), res = grid["origin"], grid["resolution"]
    runs: dict[bytes, list[str]] = {b"o": [], b"u": []}
    for i, row in enumerate(grid_rows(grid)):
        for run in RUN.finditer(row):
            x, y = flip(ox + run.start() * res, oy + (i + 1) * res).split(",")
            runs[run.group()[:1]].append(
                f'<rect x="{x}" y="{y}" width="{(run.end() - run.start()) * res:.6g}" '
                f'height="{res:.6g}"/>')
    return ['<g class="occupied" fill="#555">', *runs[b"o"], "</g>",
            '<g class="unknown" fill="#bbb">', *runs[b"u"], "</g>"]


def _arrow(name: str, at: list[float], heading: float, length: float, stroke: float,
           colour: str, flip: Callable[[float, float], str]) -> str:
    """An arrow of ``length`` from ``at`` along ``heading`` (radians from +x), its head a
    filled triangle so that it reads at any zoom."""
    x, y = at
    tip = (x + length * math.cos(heading), y + length * math.sin(heading))
    barb = 5 * stroke
    head = [tip, *((tip[0] - barb * math.cos(heading + a), tip[1] - barb * math.sin(heading + a))
                   for a in (0.45, -0.45))]
    (x1, y1), (x2, y2) = flip(x, y).split(","), flip(*tip).split(",")
    points = " ".join(flip(*p) for p in head)
    return (f'<g class={quoteattr(f"{name}-heading")} data-heading="{heading:.6g}" '
            f'stroke="{colour}" fill="{colour}"><title>{name} heading {heading:.4g} rad</title>'
            f'<line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" stroke-width="{1.5 * stroke:.3g}"/>'
            f'<polygon points="{points}" stroke="none"/></g>')


def _verdict(result: dict) -> str:
    """The curvature bound's verdict and the violations, for the path's tooltip."""
    metrics = result.get("metrics") or {}
    bound = metrics.get("curvature_bound")
    parts = []
    if bound is not None and "max_curvature" in metrics:
        within = metrics["max_curvature"] <= bound * (1 + 1e-3)
        parts.append(f"max curvature {metrics['max_curvature']:.4g} "
                     f"{'within' if within else 'over'} the bound {bound:.4g}")
    parts += [f"{v.get('constraint')} violated by {v.get('amount', 0):.4g}"
              for v in result.get("violations") or []]
    return "".join(f"; {p}" for p in parts)


def render_svg(map: dict, result: dict | None = None, width_px: int = 800) -> str:
    """The map, its obstacles (and their inflation), the path and its waypoints, and the
    start and goal with their headings when the map gives them."""
    grid = map.get("grid")
    b = map.get("bounds") or grid_extent(grid)
    w, h = b["x_max"] - b["x_min"], b["y_max"] - b["y_min"]
    stroke = max(w, h) / 400

    def flip(x: float, y: float) -> str:
        # SVG's y axis points down; the map's points up.
        return f"{x - b['x_min']:.6g},{b['y_max'] - y:.6g}"

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w:.6g} {h:.6g}" '
        f'width="{width_px}" height="{width_px * h / w:.0f}">',
        f'<rect x="0" y="0" width="{w:.6g}" height="{h:.6g}" fill="#fafafa" stroke="#333" '
        f'stroke-width="{stroke:.3g}"/>',
    ]
    if grid:
        parts += _grid_parts(grid, flip)
    robot = map.get("robot_radius", 0.0)
    for o in map.get("obstacles", []):
        if o.get("type") == "polygon":
            points = " ".join(flip(x, y) for x, y in o["points"])
            if robot > 0:
                # A stroke of twice the radius with round joins is the Minkowski sum's rim;
                # the group's opacity keeps the fill under it from showing twice.
                parts.append(f'<g class="inflated" opacity="0.3"><polygon points="{points}" '
                             f'fill="#c88" stroke="#c88" stroke-width="{2 * robot:.6g}" '
                             'stroke-linejoin="round"/></g>')
            parts.append(f'<polygon class="obstacle" points="{points}" fill="#d9534f" '
                         'fill-opacity="0.6"/>')
            continue
        cx, cy = flip(o["x"], o["y"]).split(",")
        if robot > 0:
            parts.append(f'<circle class="inflated" cx="{cx}" cy="{cy}" r="{o["r"] + robot:.6g}" '
                         f'fill="none" stroke="#c88" stroke-dasharray="{2 * stroke:.3g}" '
                         f'stroke-width="{stroke / 2:.3g}"/>')
        parts.append(f'<circle class="obstacle" cx="{cx}" cy="{cy}" r="{o["r"]:.6g}" '
                     'fill="#d9534f" fill-opacity="0.6"/>')
    if result is not None:
        points = " ".join(flip(x, y) for x, y in result["path"])
        colour = "#1f77b4" if result.get("feasible") else "#ff7f0e"
        title = (f"{result.get('algorithm')} {result.get('search')}: length "
                 f"{result.get('length', 0):.4g}, feasible {result.get('feasible')}"
                 f"{_verdict(result)}")
        parts.append(f'<polyline class="path" points="{points}" fill="none" stroke="{colour}" '
                     f'stroke-width="{2 * stroke:.3g}"><title>{title}</title></polyline>')
        for x, y in result.get("waypoints", [])[1:-1]:
            cx, cy = flip(x, y).split(",")
            parts.append(f'<circle class="waypoint" cx="{cx}" cy="{cy}" r="{3 * stroke:.3g}" '
                         f'fill="{colour}"/>')
    for name, colour in (("start", "#2ca02c"), ("goal", "#9467bd")):
        cx, cy = flip(*map[name]).split(",")
        parts.append(f'<circle class={quoteattr(name)} cx="{cx}" cy="{cy}" r="{4 * stroke:.3g}" '
                     f'fill="{colour}"/>')
        heading = map.get(f"{name}_heading")
        if heading is not None:
            parts.append(_arrow(name, map[name], heading, 20 * stroke, stroke, colour, flip))
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
