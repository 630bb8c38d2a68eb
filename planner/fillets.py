"""The drivable encoding: a polyline of free corners, each rounded by an arc of bounded curvature.

A wolf's position moves the corners of a polyline from start to goal; every corner is
rounded by a circular arc tangent to both of its legs (a fillet), of the corner's own
radius, and the path is the legs' straight parts and the arcs, sampled with every sample
of an arc on its circle. Such a path has a continuous heading and its curvature is the
inverse of the arcs' radii, so the Menger curvature of the samples is at most that, with
no spline overshoot to guard against. The first corner slides along the start heading's
ray (and the last along the goal's) when a heading is given, so that the path leaves and
arrives along them by construction.

Where a corner's arc does not fit its legs (two arcs would overlap), both shrink until they
fit and ``excess`` says by how much the tightest radius then falls short of the bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner import kernels
from planner.geometry import polyline_lengths

# Samples on each corner's arc, both tangent points included (chords of at most 1/8 of
# the arc: within 0.5 % of its radius inside it for a quarter turn).
ARC_SAMPLES = 9
# Samples of an arc in the result lie at least this far apart (normalised units), and
# farther on a map far from the origin: the Menger curvature of close samples is mostly
# the rounding of their coordinates (relative error 2 eps |x| r / chord^2), kept under
# CURVATURE_ROUNDING.
MIN_CHORD, CURVATURE_ROUNDING = 1e-6, 1e-5
# Largest turn at one corner of a seed; a longer arc is split into several corners.
MAX_CORNER = np.pi / 2
# A turn this close to a U-turn at one corner needs an arc of infinite tangent length.
MAX_TURN = np.pi - 1e-9


@dataclass(frozen=True)
class Corners:
    """Decoded paths (n, S, 2) and, per path, the summed shortfall of its arcs' radii
    below the bound (R / r - 1 over the arcs tighter than R; 0 for a drivable path)."""

    paths: np.ndarray
    excess: np.ndarray
    radius: np.ndarray  # (n, k) each corner's arc radius after fitting
    turn: np.ndarray  # (n, k) each corner's signed turn
    length: np.ndarray  # (n,) each path's polyline length


@dataclass(frozen=True)
class FilletEncoding:
    """Corners ``base`` (k, 2) moved by X @ ``moves`` (d, 2 k) within ``lower``..``upper``;
    ``radii`` (k,) each corner's arc radius, ``min_radius`` the curvature bound's radius;
    ``reserve`` the straight length kept at the start of the first leg and the end of the
    last (a heading's stub, so that the first and last segments run along it)."""

    lower: np.ndarray
    upper: np.ndarray
    base: np.ndarray
    moves: np.ndarray
    radii: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    min_radius: float
    reserve: tuple[float, float] = (0.0, 0.0)
    samples: int = ARC_SAMPLES

    @property
    def nodes(self) -> int:
        return len(self.base)

    @cached_property
    def tau(self) -> np.ndarray:
        """Where each arc is sampled, as shares of its sweep."""
        return np.linspace(0.0, 1.0, self.samples)

    def knots(self, X: np.ndarray) -> np.ndarray:
        """Start, corners and goal of each wolf: shape (n, k + 2, 2)."""
        X = np.atleast_2d(X)
        n = X.shape[0]
        P = np.empty((n, self.nodes + 2, 2))
        P[:, 0], P[:, -1] = self.start, self.goal
        np.add(self.base, (X @ self.moves).reshape(n, -1, 2), out=P[:, 1:-1])
        return P

    def corners(self, X: np.ndarray) -> Corners:
        """Every wolf's path at once (one compiled pass): legs, turns, fitted arcs."""
        return Corners(*kernels.fillets(self.knots(X), self.radii, self.min_radius,
                                        self.reserve, self.tau, MAX_TURN))

    def corners_reference(self, X: np.ndarray) -> Corners:
        """``corners`` in numpy, whole population at once: the compiled pass's oracle."""
        P = self.knots(X)
        legs = np.diff(P, axis=1)  # (n, k + 1, 2)
        length = np.linalg.norm(legs, axis=2)
        unit = legs / np.where(length > 0.0, length, 1.0)[..., None]
        u_in, u_out = unit[:, :-1], unit[:, 1:]
        cross = u_in[..., 0] * u_out[..., 1] - u_in[..., 1] * u_out[..., 0]
        turn = np.arctan2(cross, np.einsum("nkc,nkc->nk", u_in, u_out))
        half = 0.5 * np.minimum(np.abs(turn), MAX_TURN)
        tangent = self.radii * np.tan(half)  # (n, k)
        # Each leg holds the tangent lengths of the arcs at both its ends.
        n = P.shape[0]
        ends = np.zeros((n, self.nodes + 2))
        ends[:, 1:-1] = tangent
        need = ends[:, :-1] + ends[:, 1:]
        room = length.copy()
        room[:, 0] -= self.reserve[0]
        room[:, -1] -= self.reserve[1]
        room = np.maximum(room, 0.0)
        fit = np.where(need > room, room / np.where(need > 0.0, need, 1.0), 1.0)
        scale = np.minimum(fit[:, :-1], fit[:, 1:])
        radius = self.radii * scale
        tangent = tangent * scale
        bent = np.abs(turn) > 0.0
        with np.errstate(divide="ignore"):
            short = np.where(bent, self.min_radius / radius - 1.0, 0.0)
        excess = np.minimum(np.maximum(short, 0.0), 1e6).sum(axis=1)
        corner = P[:, 1:-1]
        a = corner - tangent[..., None] * u_in
        side = np.sign(turn)[..., None]
        normal = np.stack([-u_in[..., 1], u_in[..., 0]], axis=-1)
        centre = a + side * radius[..., None] * normal
        t0 = np.arctan2(a[..., 1] - centre[..., 1], a[..., 0] - centre[..., 0])
        angle = t0[..., None] + turn[..., None] * self.tau  # (n, k, m)
        arc = centre[:, :, None, :] + radius[..., None, None] * np.stack(
            [np.cos(angle), np.sin(angle)], axis=-1)
        # A corner without a turn is its own point (its arc has no radius to speak of).
        arc = np.where(bent[..., None, None], arc, corner[:, :, None, :])
        paths = np.concatenate([P[:, :1], arc.reshape(n, -1, 2), P[:, -1:]], axis=1)
        return Corners(paths, excess, radius, turn, polyline_lengths(paths))

    def decode(self, X: np.ndarray) -> np.ndarray:
        """Dense drivable paths, shape (n, S, 2), start first and goal last."""
        return self.corners(X).paths

    def path(self, x: np.ndarray, magnitude: float = 1.0) -> np.ndarray:
        """One wolf's path as the result gives it, its arcs thinned to samples at least
        MIN_CHORD apart (more, for a map whose coordinates reach ``magnitude`` times its
        size), their tangent points always kept; repeated points go."""
        c = self.corners(np.asarray(x, float)[None])
        arcs = c.paths[0, 1:-1].reshape(self.nodes, self.samples, 2)
        chord = np.abs(c.radius[0] * c.turn[0]) / (self.samples - 1)
        floor = max(MIN_CHORD, np.sqrt(2.0 * np.finfo(float).eps * magnitude
                                       * self.min_radius / CURVATURE_ROUNDING))
        stride = np.minimum(np.ceil(floor / np.maximum(chord, floor / self.samples)),
                            self.samples).astype(int)
        index = np.arange(self.samples)
        keep = index[None] % stride[:, None] == 0
        keep[:, [0, -1]] = True
        points = np.concatenate([c.paths[0, :1], arcs[keep], c.paths[0, -1:]])
        step = np.linalg.norm(np.diff(points, axis=0), axis=1)
        distinct = np.concatenate([[True], step > 1e-12])
        distinct[-1] = True
        points = points[distinct]
        if len(points) > 2 and step[-1] <= 1e-12:
            points = np.delete(points, -2, axis=0)
        return points
