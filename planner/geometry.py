"""Plane geometry over arrays: frame rotation, segment-disc distance, length, curvature."""

from __future__ import annotations

import numpy as np

from planner import kernels


def frame_angle(start: np.ndarray, goal: np.ndarray) -> float:
    """Angle of the X' axis that runs from start to goal (Eq. 20, corrected as reading R6)."""
    d = np.asarray(goal, float) - np.asarray(start, float)
    return float(np.arctan2(d[1], d[0]))


def to_frame(points: np.ndarray, origin: np.ndarray, theta: float) -> np.ndarray:
    """World -> rotated frame, Eq. (21). ``points`` has shape (..., 2)."""
    c, s = np.cos(theta), np.sin(theta)
    p = np.asarray(points, float) - origin
    return np.stack([c * p[..., 0] + s * p[..., 1], -s * p[..., 0] + c * p[..., 1]], axis=-1)


def from_frame(points: np.ndarray, origin: np.ndarray, theta: float) -> np.ndarray:
    """Rotated frame -> world, Eq. (22)."""
    c, s = np.cos(theta), np.sin(theta)
    p = np.asarray(points, float)
    world = np.stack([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]], axis=-1)
    return world + origin


def segment_point_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from each point c (shape (m, 2)) to each segment a->b (shape (..., 2)).

    Returns shape (m, ...), points first. Degenerate segments (a == b) reduce to point
    distance. Computed by a compiled kernel with no temporaries (planner.kernels).
    """
    return kernels.segment_point_distance(a, b, c)


def polyline_lengths(paths: np.ndarray) -> np.ndarray:
    """Length of each polyline in ``paths`` (shape (..., S, 2)), Eq. (18)."""
    seg = np.diff(paths, axis=-2)
    return np.sqrt(np.einsum("...k,...k->...", seg, seg)).sum(axis=-1)


def menger_curvature(paths: np.ndarray) -> np.ndarray:
    """Curvature at each interior vertex of each polyline (shape (..., S-2)).

    Menger curvature 4*area/(|ab||bc||ca|) of consecutive triples: the inverse radius of
    the circle through them, so it does not depend on how densely the curve is sampled.
    """
    a, b, c = paths[..., :-2, :], paths[..., 1:-1, :], paths[..., 2:, :]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[..., 0] * bc[..., 1] - ab[..., 1] * bc[..., 0]
    norms = np.linalg.norm(ab, axis=-1) * np.linalg.norm(bc, axis=-1) * np.linalg.norm(ca, axis=-1)
    return np.where(norms > 0.0, 2.0 * np.abs(cross) / np.where(norms > 0.0, norms, 1.0), 0.0)


def headings(path: np.ndarray) -> np.ndarray:
    """Heading (rad) at each vertex of one polyline: the direction of travel there."""
    tangent = np.gradient(path, axis=0)
    return np.arctan2(tangent[:, 1], tangent[:, 0])
