"""Exact Dubins curves: shortest forward paths of bounded curvature between poses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Pose = tuple[float, float, float]  # x, y, heading (rad, counter-clockwise from +x)

TAU = 2.0 * math.pi
WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
# Angles within this of 0 or 2*pi (radius units) are rounding, not a full loop: snapping
# them keeps q0 == q1 at length 0 and tangent cases from turning a whole extra circle.
_SNAP = 1e-12
_SIDE = {"L": 1.0, "R": -1.0, "S": 0.0}


def _mod2pi(angle: float) -> float:
    a = angle % TAU
    return 0.0 if a < _SNAP or a > TAU - _SNAP else a


def _pose(q) -> Pose:
    # Any finite heading is accepted; reducing it first keeps end headings precise.
    return float(q[0]), float(q[1]), math.remainder(float(q[2]), TAU)


@dataclass(frozen=True)
class Piece:
    """One arc or straight of a Dubins path."""

    kind: str  # "L" (counter-clockwise arc), "R" (clockwise arc), "S" (straight)
    start: Pose
    length: float
    radius: float

    @property
    def centre(self) -> np.ndarray | None:
        side = _SIDE[self.kind]
        if not side:
            return None
        (x, y, h), r = self.start, side * self.radius
        return np.array([x - r * math.sin(h), y + r * math.cos(h)])

    @property
    def sweep(self) -> float:
        return _SIDE[self.kind] * self.length / self.radius

    def _points(self, fractions: np.ndarray) -> np.ndarray:
        x, y, h = self.start
        if self.kind == "S":
            s = self.length * fractions
            return np.column_stack([x + s * math.cos(h), y + s * math.sin(h)])
        side, (cx, cy) = _SIDE[self.kind], self.centre
        ang = h + self.sweep * fractions
        # On the circle by construction, so every triple has Menger curvature 1/radius.
        return np.column_stack([cx + side * self.radius * np.sin(ang),
                                cy - side * self.radius * np.cos(ang)])

    def end(self) -> Pose:
        x, y, h = self.start
        if self.kind == "S":
            px, py = x + self.length * math.cos(h), y + self.length * math.sin(h)
        else:
            r = _SIDE[self.kind] * self.radius
            ang = h + self.sweep
            px = (x - r * math.sin(h)) + r * math.sin(ang)
            py = (y + r * math.cos(h)) - r * math.cos(ang)
        return px, py, math.remainder(h + self.sweep, TAU)


@dataclass(frozen=True)
class DubinsPath:
    """A word of three pieces (each of length >= 0) from ``start`` at turning ``radius``."""

    start: Pose
    radius: float
    word: str
    lengths: tuple[float, float, float]

    @property
    def length(self) -> float:
        return float(sum(self.lengths))

    @property
    def pieces(self) -> tuple[Piece, ...]:
        out, pose = [], self.start
        for kind, length in zip(self.word, self.lengths, strict=True):
            if length > 0.0:
                out.append(Piece(kind, pose, length, self.radius))
                pose = out[-1].end()
        return tuple(out)

    def end(self) -> Pose:
        pieces = self.pieces
        return pieces[-1].end() if pieces else self.start

    def sample(self, max_step: float, arc_step: float | None = None) -> np.ndarray:
        """Points from start to end inclusive, at most ``max_step`` apart along the path and
        a quarter turn (or ``arc_step``, if less) apart on arcs; every junction is a sample,
        but a piece too short to sample (see below) adds no samples, and the end is always
        the last."""
        pieces = self.pieces
        ends = np.array([self.start[:2]] + [p.end()[:2] for p in pieces])
        size = max(1.0, float(np.abs(ends).max()))
        arc_step = min(max_step, self.radius * math.pi / 2.0,
                       math.inf if arc_step is None else arc_step)
        # Sampling a piece of length e between samples s apart bends the polyline by about
        # rounding/e there, skipping it by e/s: below sqrt(rounding * s), skipping errs less.
        short = max(4e-12 * size, math.sqrt(2e-15 * max(size, self.radius) * arc_step))
        chunks = [ends[:1]]
        for piece in pieces:
            if piece.length < short:
                continue
            n = math.ceil(piece.length / (max_step if piece.kind == "S" else arc_step))
            n = max(1, min(n, int(piece.length / (4e-12 * size))))
            chunks.append(piece._points(np.arange(1, n + 1) / n))
        out = np.concatenate(chunks)
        if pieces and pieces[-1].length < short:
            if len(out) > 1:
                out[-1] = ends[-1]
            elif np.abs(ends[-1] - out[0]).max() >= 1e-12 * size:
                out = ends[[0, -1]]
        return out


@dataclass(frozen=True)
class PieceTable:
    """The pieces of many Dubins paths as arrays, one row per piece of positive length:
    the path it belongs to, its side (1 left, -1 right, 0 straight), start pose, length
    and radius."""

    owner: np.ndarray
    side: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    length: np.ndarray
    radius: np.ndarray

    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The straights: their ends a, b (m, 2) and owners."""
        s = self.side == 0.0
        x, y, h, d = self.x[s], self.y[s], self.heading[s], self.length[s]
        return (np.column_stack([x, y]),
                np.column_stack([x + d * np.cos(h), y + d * np.sin(h)]), self.owner[s])

    def arcs(self) -> tuple[np.ndarray, np.ndarray]:
        """The arcs as rows (cx, cy, r, start angle, counter-clockwise sweep >= 0), as
        planner.kernels.arcs_clear reads them, and their owners."""
        a = self.side != 0.0
        s, r, h = self.side[a], self.radius[a], self.heading[a]
        cx, cy = self.x[a] - s * r * np.sin(h), self.y[a] + s * r * np.cos(h)
        t0 = np.arctan2(self.y[a] - cy, self.x[a] - cx)
        sweep = s * self.length[a] / r
        # A right turn is the same arc swept counter-clockwise from its other end.
        t0 = np.where(sweep < 0.0, t0 + sweep, t0)
        return np.column_stack([cx, cy, r, t0, np.abs(sweep)]), self.owner[a]


def piece_table(paths: list[DubinsPath]) -> PieceTable:
    """Every piece of ``paths`` at once (the start poses follow from the lengths)."""
    n = len(paths)
    radius = np.array([p.radius for p in paths], float).reshape(n)
    side = np.array([[_SIDE[k] for k in p.word] for p in paths], float).reshape(n, 3)
    length = np.array([p.lengths for p in paths], float).reshape(n, 3)
    start = np.array([p.start for p in paths], float).reshape(n, 3)
    x, y, h = start.T
    poses = []
    for j in range(3):  # each piece starts where the one before it ends
        poses.append((x, y, h))
        s, d = side[:, j], length[:, j]
        h1 = h + s * d / radius
        arc = s != 0.0
        x = np.where(arc, x + s * radius * (np.sin(h1) - np.sin(h)), x + d * np.cos(h))
        y = np.where(arc, y - s * radius * (np.cos(h1) - np.cos(h)), y + d * np.sin(h))
        h = h1
    px, py, ph = (np.stack(v, axis=1).ravel() for v in zip(*poses, strict=True))
    keep = length.ravel() > 0.0
    owner = np.repeat(np.arange(n), 3)
    return PieceTable(owner[keep], side.ravel()[keep], px[keep], py[keep], ph[keep],
                      length.ravel()[keep], np.repeat(radius, 3)[keep])


def _word(word: str, a: float, b: float, d: float) -> tuple[float, float, float] | None:
    """(t, p, q) in radius units for one word, alpha/beta/d as in LaValle 15.3.1 and Shkel
    & Lumelsky 2001 (frame: start at the origin, goal on +x at distance d), or None."""
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    # Vector between the two circles' centres, computed directly: 2 + d^2 - 2cos(a-b)...
    # loses all digits of a short straight to cancellation.
    vx, vy = {"LSL": (d + sa - sb, cb - ca), "RSR": (d - sa + sb, ca - cb),
              "LSR": (d + sa + sb, -ca - cb), "RSL": (d - sa - sb, ca + cb),
              "LRL": (d + sa - sb, cb - ca), "RLR": (d - sa + sb, ca - cb)}[word]
    dc, th = math.hypot(vx, vy), math.atan2(vy, vx)
    if word in ("LSL", "RSR"):
        if dc < _SNAP:  # concentric circles: one arc, and a straight of no direction
            dc, th = 0.0, (a if word == "LSL" else b)
        sign = 1.0 if word == "LSL" else -1.0
        return _mod2pi(sign * (th - a)), dc, _mod2pi(sign * (b - th))
    if word in ("LSR", "RSL"):
        # dc^2 - 4, with vy^2 - 4 = (cos a + cos b - 2)(cos a + cos b + 2) written through
        # half-angle sines: (dc - 2)(dc + 2) loses the digits of a short straight between
        # circles that nearly touch, enough to rank LSR below the exact LSL.
        p_sq = vx * vx - 2.0 * (math.sin(0.5 * a) ** 2 + math.sin(0.5 * b) ** 2) * (ca + cb + 2.0)
        if p_sq < -1e-10:
            return None
        p = math.sqrt(max(p_sq, 0.0))
        if word == "LSR":
            th += math.atan2(2.0, p)
            return _mod2pi(th - a), p, _mod2pi(th - b)
        th -= math.atan2(2.0, p)
        return _mod2pi(a - th), p, _mod2pi(b - th)
    # The middle circle touches both: a triangle of sides 2, 2, dc, whose apex angle
    # 2 asin(dc/4) keeps its digits when the circles nearly coincide (acos(1 - dc^2/8) not).
    if dc > 4.0 + 1e-10:
        return None
    p = _mod2pi(TAU - 2.0 * math.asin(min(1.0, dc / 4.0)))
    if word == "RLR":
        t = _mod2pi(a - th + p / 2.0)
        return t, p, _mod2pi(a - b - t + p)
    t = _mod2pi(th - a + p / 2.0)
    return t, p, _mod2pi(b - a - t + p)


def dubins_paths(q0: Pose, q1: Pose, radius: float) -> list[DubinsPath]:
    """Every feasible word's path from q0 to q1, shortest first."""
    (x0, y0, h0), (x1, y1, h1) = _pose(q0), _pose(q1)
    dx, dy = (x1 - x0) / radius, (y1 - y0) / radius
    d = math.hypot(dx, dy)
    th = math.atan2(dy, dx) if d > 0.0 else h0
    a, b = _mod2pi(h0 - th), _mod2pi(h1 - th)
    paths = []
    for word in WORDS:
        tpq = _word(word, a, b, d)
        if tpq is not None:
            lengths = tuple(radius * v for v in tpq)
            paths.append(DubinsPath((x0, y0, h0), radius, word, lengths))
    return sorted(paths, key=lambda p: p.length)


def dubins_shortest(q0: Pose, q1: Pose, radius: float) -> DubinsPath:
    """The shortest forward path of curvature at most 1/radius from q0 to q1."""
    return dubins_paths(q0, q1, radius)[0]


def dubins_to_point(q0: Pose, point, radius: float) -> float:
    """Exact shortest length from pose q0 to a point, final heading free (the relaxed
    Dubins problem: the optimum is CS or CC; Bui, Souères, Boissonnat, Laumond 1994)."""
    x0, y0, h0 = _pose(q0)
    gx, gy = (float(point[0]) - x0) / radius, (float(point[1]) - y0) / radius
    x = math.cos(h0) * gx + math.sin(h0) * gy  # the point in q0's frame, radius units
    y = -math.sin(h0) * gx + math.cos(h0) * gy
    best = math.inf
    for side in (1.0, -1.0):
        # Mirror the right turn onto the left: the first circle is centred at (0, 1).
        vx, vy = x, side * y - 1.0
        dc, psi = math.hypot(vx, vy), math.atan2(vy, vx)
        # atan2 forms of acos(1/dc) and acos(k) below keep their digits near the circles.
        if dc >= 1.0 - 1e-12:  # CS: arc to the tangent through the point, then straight
            straight = math.sqrt(max(0.0, (dc - 1.0) * (dc + 1.0)))
            best = min(best, _mod2pi(psi - math.atan(straight) + math.pi / 2.0) + straight)
        # CC: then a second, opposite circle through the point, touching the first, whose
        # centre is 2 from the first's and 1 from the point: cos(angle) = k at the first's.
        one_minus_k = (dc - 1.0) * (3.0 - dc) / (4.0 * dc) if dc > 0.0 else -math.inf
        if one_minus_k >= -1e-12:
            k = 1.0 - max(one_minus_k, 0.0)
            turn = math.atan2(math.sqrt(max(one_minus_k, 0.0) * (1.0 + k)), k)
            for sign in (1.0, -1.0):
                t = _mod2pi(psi + math.pi / 2.0 + sign * turn)
                ex, ey = math.sin(t), -math.cos(t)  # first centre -> junction
                u = math.atan2(-ey, -ex) - math.atan2(vy - 2.0 * ey, vx - 2.0 * ex)
                best = min(best, t + _mod2pi(u))
    return radius * best


def dubins_from_point(point, q1: Pose, radius: float) -> float:
    """The same, arriving at pose q1 from a point with free initial heading (reverse)."""
    x1, y1, h1 = _pose(q1)
    # Driven backwards, a forward path of bounded curvature is one from q1 turned about.
    return dubins_to_point((x1, y1, h1 + math.pi), point, radius)
