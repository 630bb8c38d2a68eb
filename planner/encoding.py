"""Decoders from a population matrix to dense cubic-spline paths (1-D, 2-D and route searches)."""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Self

import numpy as np

from planner import kernels
from planner.geometry import frame_angle, from_frame
from planner.kernels import compiled
from planner.maps import Map

# Route search: dense samples per interval, ``samples_per_segment`` per 1/ROUTE_SPANS of the
# route's length but at least ROUTE_MIN_SAMPLES (the verified seed decides if that is enough).
ROUTE_SPANS, ROUTE_MIN_SAMPLES = 2, 3


def spline_basis(knots: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """Matrix B (S, K) with spline(values)(dense) == B @ values for any knot values
    (``knots`` strictly increasing).

    A not-a-knot cubic spline is linear in its knot values, so splining the identity once
    gives the whole population's dense paths as one matrix product per iteration. The
    spline is scipy's CubicSpline, written out: its end conditions (a line through two
    knots, a parabola through three) and its piecewise-polynomial form, without the
    general-purpose checks that made it a tenth of a small plan's time; compiled, since
    numpy's calls on a few knots were a twentieth of a small plan's time.
    """
    x = np.ascontiguousarray(knots, float)
    h = np.diff(x)
    # The end conditions' squares as numpy takes them (pow, which may differ from h * h in
    # the last bit): the compiled basis is then numpy's to the bit.
    return _spline_basis(x, np.ascontiguousarray(dense, float), h[0] ** 2, h[-1] ** 2)


@compiled
def _spline_basis(x, dense, first_square, last_square):
    k = x.shape[0]
    h = np.empty(k - 1)
    slope = np.zeros((k - 1, k))  # of the identity's knot values, per interval
    for j in range(k - 1):
        h[j] = x[j + 1] - x[j]
        slope[j, j], slope[j, j + 1] = -1.0 / h[j], 1.0 / h[j]
    if k == 2:
        s = np.empty((2, k))
        s[0], s[1] = slope[0], slope[0]
    else:
        # The slopes s at the knots: M s = rhs, one column per knot value.
        M, rhs = np.zeros((k, k)), np.empty((k, k))
        if k == 3:
            M[0, 0], M[0, 1], M[2, 1], M[2, 2] = 1.0, 1.0, 1.0, 1.0
            M[1, 0], M[1, 1], M[1, 2] = h[1], 2.0 * (h[0] + h[1]), h[0]
            for c in range(k):
                rhs[0, c] = 2.0 * slope[0, c]
                rhs[1, c] = 3.0 * (h[0] * slope[1, c] + h[1] * slope[0, c])
                rhs[2, c] = 2.0 * slope[1, c]
        else:
            for i in range(1, k - 1):
                M[i, i - 1], M[i, i], M[i, i + 1] = h[i], 2.0 * (h[i - 1] + h[i]), h[i - 1]
                for c in range(k):
                    rhs[i, c] = 3.0 * (h[i] * slope[i - 1, c] + h[i - 1] * slope[i, c])
            d0, d1 = x[2] - x[0], x[k - 1] - x[k - 3]
            M[0, 0], M[0, 1] = h[1], d0
            M[k - 1, k - 2], M[k - 1, k - 1] = d1, h[k - 3]
            w0 = (h[0] + 2.0 * d0) * h[1]
            w1 = (2.0 * d1 + h[k - 2]) * h[k - 3]
            for c in range(k):
                rhs[0, c] = (w0 * slope[0, c] + first_square * slope[1, c]) / d0
                rhs[k - 1, c] = (last_square * slope[k - 3, c] + w1 * slope[k - 2, c]) / d1
        s = np.linalg.solve(M, rhs)
    # Each interval's cubic in powers of the distance from its left knot.
    c3, c2 = np.empty((k - 1, k)), np.empty((k - 1, k))
    for j in range(k - 1):
        for c in range(k):
            t = (s[j, c] + s[j + 1, c] - 2.0 * slope[j, c]) / h[j]
            c3[j, c] = t / h[j]
            c2[j, c] = (slope[j, c] - s[j, c]) / h[j] - t
    out = np.empty((dense.shape[0], k))
    for q in range(dense.shape[0]):
        v = dense[q]
        lo, hi = 0, k  # searchsorted(x, v, side="right")
        while lo < hi:
            mid = (lo + hi) // 2
            if x[mid] <= v:
                lo = mid + 1
            else:
                hi = mid
        i = min(max(lo - 1, 0), k - 2)
        u = v - x[i]
        for c in range(k):
            out[q, c] = ((c3[i, c] * u + c2[i, c]) * u + s[i, c]) * u + (1.0 if c == i else 0.0)
    return out


def warm_up() -> None:
    """Compile (or load from the cache) the spline basis for the types its wrapper passes."""
    spline_basis(np.array([0.0, 0.5, 1.0]), np.linspace(0.0, 1.0, 3))


@dataclass(frozen=True)
class Encoding(ABC):
    """How a wolf's position vector maps to a path: knots affine in the position, and a
    spline through them at fixed parameters (``stations``); bounds are per dimension."""

    lower: np.ndarray
    upper: np.ndarray
    basis: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    stations: np.ndarray

    @property
    def nodes(self) -> int:
        return self.basis.shape[1] - 2

    def with_ranges(self, lower: np.ndarray, upper: np.ndarray) -> Self:
        return dataclasses.replace(self, lower=lower, upper=upper)

    @abstractmethod
    def knots(self, X: np.ndarray) -> np.ndarray:
        """Start, free nodes and goal of each wolf: shape (n, nodes + 2, 2)."""

    @cached_property
    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(W, b) with decode(X) == X @ W + b, flattened to S * 2 columns.

        Knots are affine in X and the spline is linear in its knots, so one matrix of the
        population's paths comes from one product, whatever the search. The end columns
        are pinned: W's are zero and b's are start and goal exactly, so that rounding never
        moves start or goal a hair outside a wall they lie on.
        """
        d = len(self.lower)
        offset = self.basis @ self.knots(np.zeros((1, d)))[0]
        unit = self.basis @ self.knots(np.eye(d)) - offset
        W, b = np.ascontiguousarray(unit.reshape(d, -1)), offset.reshape(-1).copy()
        W[:, [0, 1, -2, -1]] = 0.0
        b[[0, 1]], b[[-2, -1]] = self.start, self.goal
        return W, b

    def decode(self, X: np.ndarray) -> np.ndarray:
        """Dense smoothed paths, shape (n, S, 2), start first and goal last (Eq. 15)."""
        return kernels.decode(X, *self.affine)


@dataclass(frozen=True)
class FrameEncoding(Encoding):
    """The 1-D search (Section 4.2): nodes at fixed X' stations of the frame rotated onto
    the start-goal line (angle ``theta``), each free only in its Y' offset."""

    theta: float

    def knots(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        # Eq. (19): only the Y' offsets are free; the X' stations are fixed.
        local = np.zeros((X.shape[0], self.nodes + 2, 2))
        local[:, :, 0] = self.stations
        local[:, 1:-1, 1] = X
        return from_frame(local, self.start, self.theta)


@dataclass(frozen=True)
class PlaneEncoding(Encoding):
    """The 2-D search (Section 4.1): each wolf holds (x, y) of every free node."""

    def knots(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        n = X.shape[0]
        # Eq. (14).
        mid = X.reshape(n, self.nodes, 2)
        ends = np.broadcast_to(self.start, (n, 1, 2)), np.broadcast_to(self.goal, (n, 1, 2))
        return np.concatenate([ends[0], mid, ends[1]], axis=1)


@dataclass(frozen=True)
class RouteEncoding(Encoding):
    """The route search: base knots ``points`` on the route (start, nodes, goal); each
    variable moves its knot ``var_knot`` along its unit direction; ``knot_index`` is each
    knot's index among the dense samples."""

    points: np.ndarray
    var_knot: np.ndarray
    directions: np.ndarray
    knot_index: np.ndarray

    @cached_property
    def moves(self) -> np.ndarray:
        """Matrix (variables, knots * 2) from offsets to knot displacements."""
        out = np.zeros((len(self.var_knot), len(self.points), 2))
        out[np.arange(len(self.var_knot)), self.var_knot] = self.directions
        return out.reshape(len(self.var_knot), -1)

    def knots(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        # Each variable moves its knot along a fixed direction: still linear in X.
        return self.points[None] + (X @ self.moves).reshape(X.shape[0], -1, 2)


def path_samples(nodes: int, samples_per_segment: int) -> int:
    """Dense samples of a path with ``nodes`` free nodes in the 1-D and 2-D encodings, and
    the most a route encoding of as many nodes may grow to."""
    return (nodes + 1) * samples_per_segment + 1


def make_encoding(m: Map, search: str, nodes: int, samples_per_segment: int) -> Encoding:
    """The 1-D (rotated frame, Section 4.2) or 2-D (Section 4.1) encoding of ``m``."""
    k = nodes + 2
    dense = np.linspace(0.0, 1.0, path_samples(nodes, samples_per_segment))
    x_min, x_max, y_min, y_max = m.bounds
    if search == "1d":
        theta = frame_angle(m.start, m.goal)
        span = float(np.hypot(*(m.goal - m.start)))
        stations = np.linspace(0.0, span, k)
        lower, upper = _station_ranges(m, theta, stations[1:-1])
        return FrameEncoding(lower, upper, spline_basis(stations / span, dense), m.start,
                             m.goal, stations, theta)
    if search == "2d":
        stations = np.linspace(0.0, 1.0, k)
        lower = np.tile([x_min, y_min], nodes).astype(float)
        upper = np.tile([x_max, y_max], nodes).astype(float)
        return PlaneEncoding(lower, upper, spline_basis(stations, dense), m.start, m.goal,
                             stations)
    raise ValueError(f"unknown search {search!r}")


def route_counts(stations: np.ndarray, samples_per_segment: int) -> np.ndarray:
    """Dense samples per interval between ``stations``: a short interval gets fewer than a
    long one (``samples_per_segment`` per 1/ROUTE_SPANS of the route, at least
    ROUTE_MIN_SAMPLES and at most ``samples_per_segment`` per interval), so that stations
    packed round a disc do not multiply the cost of each path."""
    lengths = np.diff(stations)
    return np.clip(np.ceil(ROUTE_SPANS * samples_per_segment * lengths / stations[-1]),
                   ROUTE_MIN_SAMPLES, samples_per_segment).astype(int)


def route_encoding(m: Map, line: np.ndarray, stations: np.ndarray, counts: np.ndarray,
                   two_way: np.ndarray | None = None) -> RouteEncoding:
    """The route search's encoding along the polyline ``line`` at arc-length ``stations``
    (first 0, last the route's length), ``counts`` dense samples per interval between
    them; node ranges are left open for the caller.

    Every interior knot moves along the route's normal; the knots at the stations in
    ``two_way`` also along the route itself. Knots are splined over arc length.
    """
    # A repeated vertex (two tangent points that coincide) has no direction to lend.
    repeated = np.concatenate([[False], np.all(line[1:] == line[:-1], axis=1)])
    line = line[~repeated]
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    points = np.stack([np.interp(stations, s, line[:, 0]), np.interp(stations, s, line[:, 1])],
                      axis=1)
    points[0], points[-1] = m.start, m.goal
    # The route's direction at each interior station: its polyline segment there, or the
    # mean of the two segments meeting at a vertex.
    inner = stations[1:-1]
    after = np.clip(np.searchsorted(s, inner, side="right") - 1, 0, len(seg) - 1)
    before = np.clip(np.searchsorted(s, inner, side="left") - 1, 0, len(seg) - 1)
    unit = np.diff(line, axis=0) / np.where(seg > 0, seg, 1.0)[:, None]
    tangent = unit[after] + unit[before]
    size = np.linalg.norm(tangent, axis=1, keepdims=True)
    # Segments that double back at a vertex (a route touching a rim and turning back
    # along it) cancel: the segment after the station lends its direction alone.
    tangent = np.where(size > 1e-12, tangent / np.where(size > 1e-12, size, 1.0), unit[after])
    normals = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    var_knot = np.arange(1, len(stations) - 1)
    directions = normals
    if two_way is not None and len(two_way):
        extra = np.searchsorted(stations, two_way)
        var_knot = np.concatenate([var_knot, extra])
        directions = np.concatenate([normals, tangent[extra - 1]])
    t = stations / total
    # np.linspace(t[i], t[i + 1], counts[i], endpoint=False) for every interval at once.
    interval = np.repeat(np.arange(len(counts)), counts)
    step = np.arange(len(interval)) - np.repeat(np.cumsum(counts) - counts, counts)
    dense = np.append(step * (np.diff(t) / counts)[interval] + t[interval], 1.0)
    knot_index = np.concatenate([[0], np.cumsum(counts)])
    basis = spline_basis(t, dense)
    open_range = np.zeros(len(var_knot))
    return RouteEncoding(open_range, open_range, basis, m.start, m.goal, stations, points,
                         var_knot, directions, knot_index)


def route_path_samples(nodes: int, samples_per_segment: int) -> int:
    """Most dense samples a route encoding of ``nodes`` free nodes has at route_counts
    (each interval has at most ``samples_per_segment`` and max(k, ceil(x)) <= x + k)."""
    intervals = nodes + 1
    return min(intervals * samples_per_segment,
               ROUTE_SPANS * samples_per_segment + ROUTE_MIN_SAMPLES * intervals) + 1


def _station_ranges(m: Map, theta: float, stations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of Y' at each X' station that keeps the node inside the bounds.

    The line X' = station crosses the rectangle in one interval that contains 0, because the
    start-goal segment lies inside the (convex) bounds.
    """
    x_min, x_max, y_min, y_max = m.bounds
    u = np.array([np.cos(theta), np.sin(theta)])
    normal = np.array([-u[1], u[0]])
    base = m.start + stations[:, None] * u
    lo = np.full(len(stations), -np.inf)
    hi = np.full(len(stations), np.inf)
    for axis, (a, b) in enumerate(((x_min, x_max), (y_min, y_max))):
        nk = normal[axis]
        if abs(nk) < 1e-12:
            continue
        s1, s2 = (a - base[:, axis]) / nk, (b - base[:, axis]) / nk
        lo = np.maximum(lo, np.minimum(s1, s2))
        hi = np.minimum(hi, np.maximum(s1, s2))
    return lo, hi
