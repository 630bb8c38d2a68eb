"""Draw a map, its obstacles and a planned path as a standalone SVG."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr


def render_svg(map: dict, result: dict | None = None, width_px: int = 800) -> str:
    b = map["bounds"]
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
    robot = map.get("robot_radius", 0.0)
    for o in map.get("obstacles", []):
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
                 f"{result.get('length', 0):.4g}, feasible {result.get('feasible')}")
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
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
