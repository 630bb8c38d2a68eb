"""Compiled kernels: the affine path decoder, a population's fitness, one path's metrics, distances.

Each kernel walks a path once, segment by segment, against only the discs that can touch
that segment (those near a run of segments, or those the obstacle grid of planner.spatial
lists for it), with no array of (segment, disc) pairs; the per-segment terms of one path
go to a small reused buffer and are summed pairwise in numpy's order. numba compiles the
kernels once per process (``warm_up``, called by planner.runtime) and caches the machine
code on disk; the Python wrappers below fix every argument's dtype and layout, so a
request never meets a signature that was not compiled beforehand.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

# An infeasible path costs more than any feasible one (feasibility first): lengths are in
# map units normalised to a longest side of 1, so no sensible path is this long.
INFEASIBLE_OFFSET = 1.0e3


def _jit(fn, **options):
    try:
        return njit(cache=True, nogil=True, **options)(fn)
    except RuntimeError:
        return njit(nogil=True, **options)(fn)


def compiled(fn):
    """numba-compile ``fn`` with an on-disk cache, or without one where no cache directory
    is writable (a read-only install with a read-only home): the process then compiles
    once at start-up instead of loading."""
    return _jit(fn)


def threaded(fn):
    """``compiled``, with its ``prange`` loops run on numba's threads."""
    return _jit(fn, parallel=True)


def inlined(fn):
    """``compiled``, and inlined into every kernel that calls it: a compiled call that
    passes arrays costs a reference-count round trip (a sixth of the fitness time)."""
    return _jit(fn, inline="always")


# A disc is scored exactly only if its centre may lie within r (+ the nearest rim so far)
# of the segment; the squared test in front skips the square root for all others and is
# loosened by this factor so that rounding can never skip a disc that counts.
_SKIP_SLACK = 1.0 + 1e-9
# A bounding-box gap, a lower bound of the exact distance, skips an obstacle only beyond
# its limit by this much more (normalised map units, coordinates of order 1): the exact
# test's rounding is absolute, a few ulps of the coordinates, which the relative slack
# alone does not cover at a point robot's edge radius of 1e-7.
_BOX_ROUNDING = 1e-12
# Segments per run that share one bounding-box pass over the discs (one-cell index only).
_RUN = 8
# numpy's pairwise summation adds blocks of up to this many items with eight lanes.
_BLOCK = 128
# A population's fitness is split over threads (where a plan is given more than one) from
# this many path segments (agents x segments a path) on: below it, handing out the work
# costs more than it saves (the paper's 300 agents x 80 segments gain, 50 x 80 would not).
THREADED_SEGMENTS = 8192


# Obstacle rows as the kernels read them: a capsule (the segment a -> a + e, radius r) with
# 1 / |e|^2 precomputed; a disc is a capsule with e = 0 (and inv 0). A scene of discs alone
# keeps the disc rows (x, y, r): half the memory to walk, and disc maps score as fast as
# before capsules came.
AX, AY, EX, EY, EINV, RADIUS = range(6)


class Grid(NamedTuple):
    """A planner.spatial index as the kernels read it: the obstacle rows, the levels' cell
    size, origin and shape, and the CSR table of every level's cells (see GridIndex)."""

    obstacles: np.ndarray
    cell0: float
    origin: np.ndarray
    columns: np.ndarray
    rows: np.ndarray
    bases: np.ndarray
    starts: np.ndarray
    members: np.ndarray
    reach: float
    units: int


class Bounds(NamedTuple):
    x_min: float
    x_max: float
    y_min: float
    y_max: float


class Weights(NamedTuple):
    """How a path's terms make its cost (objectives.PathCost)."""

    flat: bool
    penalty: float
    smoothness: float
    safety: float
    safety_margin: float


@inlined
def _radius(obstacles, j):
    if obstacles.shape[1] == 3:
        return obstacles[j, 2]
    return obstacles[j, 5]


@inlined
def _row(obstacles, j):
    """(ax, ay, ex, ey, 1 / |e|^2, r) of obstacle row j, a disc row or a capsule row."""
    if obstacles.shape[1] == 3:
        return obstacles[j, 0], obstacles[j, 1], 0.0, 0.0, 0.0, obstacles[j, 2]
    return (obstacles[j, 0], obstacles[j, 1], obstacles[j, 2], obstacles[j, 3],
            obstacles[j, 4], obstacles[j, 5])


@inlined
def _point_segment2(px, py, ax, ay, dx, dy, inv):
    """Squared distance from p to the segment a -> a + d (inv = 1 / |d|^2, 0 if d = 0)."""
    wx, wy = px - ax, py - ay
    t = min(max((wx * dx + wy * dy) * inv, 0.0), 1.0)
    wx -= t * dx
    wy -= t * dy
    return wx * wx + wy * wy


@inlined
def _capsule2(ax, ay, dx, dy, inv, obstacles, j):
    """Squared distance from the segment a -> a + d to obstacle row j's segment; for a disc
    the arithmetic is the point test's, so disc maps score exactly as they always did."""
    if obstacles.shape[1] == 3:
        return _point_segment2(obstacles[j, 0], obstacles[j, 1], ax, ay, dx, dy, inv)
    qx, qy, ex, ey = obstacles[j, AX], obstacles[j, AY], obstacles[j, EX], obstacles[j, EY]
    if ex == 0.0 and ey == 0.0:
        return _point_segment2(qx, qy, ax, ay, dx, dy, inv)
    c1 = dx * (qy - ay) - dy * (qx - ax)
    c2 = dx * (qy + ey - ay) - dy * (qx + ex - ax)
    c3 = ex * (ay - qy) - ey * (ax - qx)
    c4 = ex * (ay + dy - qy) - ey * (ax + dx - qx)
    if ((c1 < 0.0 < c2) or (c2 < 0.0 < c1)) and ((c3 < 0.0 < c4) or (c4 < 0.0 < c3)):
        return 0.0  # the two segments cross
    einv = obstacles[j, EINV]
    return min(_point_segment2(qx, qy, ax, ay, dx, dy, inv),
               _point_segment2(qx + ex, qy + ey, ax, ay, dx, dy, inv),
               _point_segment2(ax, ay, qx, qy, ex, ey, einv),
               _point_segment2(ax + dx, ay + dy, qx, qy, ex, ey, einv))


@inlined
def _box_gap2(lo_x, hi_x, lo_y, hi_y, obstacles, j):
    """Squared distance from the box to obstacle row j's segment's bounding box."""
    if obstacles.shape[1] == 3:
        cx, cy = obstacles[j, 0], obstacles[j, 1]
        gx = max(lo_x - cx, 0.0, cx - hi_x)
        gy = max(lo_y - cy, 0.0, cy - hi_y)
        return gx * gx + gy * gy
    ax, ex = obstacles[j, AX], obstacles[j, EX]
    ay, ey = obstacles[j, AY], obstacles[j, EY]
    gx = max(lo_x - max(ax, ax + ex), 0.0, min(ax, ax + ex) - hi_x)
    gy = max(lo_y - max(ay, ay + ey), 0.0, min(ay, ay + ey) - hi_y)
    return gx * gx + gy * gy


@inlined
def _beyond(box2, lim):
    """Whether a squared bounding-box gap ``box2`` rules out coming within ``lim``."""
    reach = lim + _BOX_ROUNDING
    return box2 > reach * reach * _SKIP_SLACK


@inlined
def _cell(ax, ay, dx, dy, len2, cell0, ox, oy, columns, rows, bases):
    """Global id of the grid cell that lists every disc near the segment a -> a + d: at the
    finest level whose cell size is at least the segment's half-length, the cell holding
    its midpoint (clipped to the grid)."""
    top = len(columns) - 1
    if top == 0 and columns[0] == 1 and rows[0] == 1:
        return 0
    half = 0.5 * math.sqrt(len2)
    level, size = 0, cell0
    while level < top and half > size:
        level += 1
        size *= 2.0
    cols, nrows = columns[level], rows[level]
    fx = (ax + 0.5 * dx - ox) / size
    fy = (ay + 0.5 * dy - oy) / size
    ix = int(min(max(fx, 0.0), cols - 1.0)) if fx == fx else 0
    iy = int(min(max(fy, 0.0), nrows - 1.0)) if fy == fy else 0
    return bases[level] + iy * cols + ix


@inlined
def _scored(dist2, r, total, nearest, reach):
    """``total`` depth and ``nearest`` rim (within ``reach``) with one more obstacle at
    squared distance ``dist2`` of radius ``r``."""
    lim = r + nearest if nearest > 0.0 else r
    if dist2 > lim * lim * _SKIP_SLACK:
        return total, nearest
    gap = math.sqrt(dist2) - r
    if gap < 0.0:
        total += -gap / r
    if gap < nearest and reach > 0.0:
        nearest = gap
    return total, nearest


@inlined
def _walk(path, grid, bounds, bending, near, terms):
    """One pass over the polyline ``path`` (S vertices) that fills ``terms`` (5, S): per
    segment k its length (row 0), summed depth max(0, 1 - d/r) over the discs (row 1),
    smallest rim distance, at most ``reach`` and 0 when ``reach`` is 0 (row 2), and, if
    ``bending``, the bending energy at vertex k + 1 (row 3); per vertex its distance
    outside the bounds (row 4).

    The lengths, the bounds and the bending come first, each in a loop of its own that
    carries no branch and so vectorises; only then are the discs visited. With one cell
    (few discs) a run of segments first keeps, in ``near``, only the discs within
    r + reach of the run's bounding box, and a run that keeps none costs nothing more;
    with a grid the segment's cell has done so. Both are written out here rather than
    called per run or segment: a call that passes arrays costs a reference-count round
    trip, which was half of the fitness time.
    """
    segments = path.shape[0] - 1
    # Every field in a local of its own: read through the tuple inside the loops, the
    # fitness took 5 % longer.
    obstacles, cell0, origin, columns, rows, bases, starts, members, reach, _ = grid
    x_min, x_max, y_min, y_max = bounds
    for k in range(segments):
        dx, dy = path[k + 1, 0] - path[k, 0], path[k + 1, 1] - path[k, 1]
        terms[0, k] = math.sqrt(dx * dx + dy * dy)
    for k in range(segments + 1):
        x, y = path[k, 0], path[k, 1]
        terms[4, k] = (max(0.0, x_min - x) + max(0.0, x - x_max)
                       + max(0.0, y_min - y) + max(0.0, y - y_max))
    if bending:
        for k in range(1, segments):
            kappa = _menger(path[k - 1, 0], path[k - 1, 1], path[k, 0], path[k, 1],
                            path[k + 1, 0], path[k + 1, 1])
            terms[3, k - 1] = kappa * kappa * 0.5 * (terms[0, k] + terms[0, k - 1])
    ox, oy = origin[0], origin[1]
    single = len(columns) == 1 and columns[0] == 1 and rows[0] == 1
    # Chosen once: assigning an array inside the loop would cost a reference count each time.
    ids = near if single else members
    # Tested once here, not per obstacle: disc rows take the point test's arithmetic, which
    # skips the capsule's projection.
    discs = obstacles.shape[1] == 3
    kept = 0
    for c0 in range(0, segments, _RUN):
        c1 = min(c0 + _RUN, segments)
        if single:
            lo_x = hi_x = path[c0, 0]
            lo_y = hi_y = path[c0, 1]
            for k in range(c0 + 1, c1 + 1):
                lo_x, hi_x = min(lo_x, path[k, 0]), max(hi_x, path[k, 0])
                lo_y, hi_y = min(lo_y, path[k, 1]), max(hi_y, path[k, 1])
            kept = 0
            for j in range(obstacles.shape[0]):
                if discs:
                    cx, cy = obstacles[j, 0], obstacles[j, 1]
                    gx = max(lo_x - cx, 0.0, cx - hi_x)
                    gy = max(lo_y - cy, 0.0, cy - hi_y)
                    lim = obstacles[j, 2] + reach
                    box2 = gx * gx + gy * gy
                else:
                    lim = obstacles[j, RADIUS] + reach
                    box2 = _box_gap2(lo_x, hi_x, lo_y, hi_y, obstacles, j)
                if not _beyond(box2, lim):
                    near[kept] = j
                    kept += 1
        for k in range(c0, c1):
            if single and kept == 0:
                terms[1, k], terms[2, k] = 0.0, reach
                continue
            ax, ay = path[k, 0], path[k, 1]
            dx, dy = path[k + 1, 0] - ax, path[k + 1, 1] - ay
            len2 = dx * dx + dy * dy
            if single:
                first, last = 0, kept
            else:
                cell = _cell(ax, ay, dx, dy, len2, cell0, ox, oy, columns, rows, bases)
                first, last = starts[cell], starts[cell + 1]
            inv = 1.0 / len2 if len2 > 0.0 else 0.0
            total, nearest = 0.0, reach
            if discs:  # two loops, so that the disc loop carries no test of the row's kind
                for m in range(first, last):
                    j = ids[m]
                    r = obstacles[j, 2]
                    dist2 = _point_segment2(obstacles[j, 0], obstacles[j, 1], ax, ay, dx, dy,
                                            inv)
                    total, nearest = _scored(dist2, r, total, nearest, reach)
            else:
                # The gap between bounding boxes is a lower bound of the capsule's distance
                # and a fifth of its cost: most of a cell's capsules fail it.
                lo_x, hi_x = min(ax, path[k + 1, 0]), max(ax, path[k + 1, 0])
                lo_y, hi_y = min(ay, path[k + 1, 1]), max(ay, path[k + 1, 1])
                for m in range(first, last):
                    j = ids[m]
                    r = obstacles[j, RADIUS]
                    lim = r + nearest if nearest > 0.0 else r
                    if _beyond(_box_gap2(lo_x, hi_x, lo_y, hi_y, obstacles, j), lim):
                        continue
                    dist2 = _capsule2(ax, ay, dx, dy, inv, obstacles, j)
                    total, nearest = _scored(dist2, r, total, nearest, reach)
            terms[1, k], terms[2, k] = total, nearest


@inlined
def _path_cost(path, grid, bounds, weights, near, terms):
    """The fitness of one path (see objectives.PathCost); ``near`` and ``terms`` are
    scratch buffers of _walk's sizes."""
    s = path.shape[0]
    segments = s - 1
    cells = max(1, grid.units) * segments
    flat, penalty_weight, smoothness_weight, safety_weight, safety_margin = weights
    smooth = smoothness_weight != 0.0
    safety = safety_weight != 0.0 and safety_margin > 0.0 and grid.obstacles.shape[0] > 0
    _walk(path, grid, bounds, smooth, near, terms)
    # Summed pairwise like numpy's sum (see _sum).
    length = _sum(terms[0], 0, segments)  # Eq. (18)
    depth = _sum(terms[1], 0, segments)
    outside = _sum(terms[4], 0, s)
    violation = depth / cells + outside / s
    infeasible = violation > 0.0
    if flat:  # the paper's "very big value" (Section 4.1, Step 3)
        cost = INFEASIBLE_OFFSET if infeasible else length
    else:
        cost = length * (1.0 + penalty_weight * violation)
        if infeasible:
            cost += INFEASIBLE_OFFSET
    if smooth:
        cost += smoothness_weight * _sum(terms[3], 0, segments - 1)
    if safety:
        for k in range(segments):
            terms[2, k] = min(max(1.0 - terms[2, k] / safety_margin, 0.0), 1.0)
        cost += safety_weight * length * (_sum(terms[2], 0, segments) / segments)
    return cost


@inlined
def _affine_path(x, W, b, flat):
    """flat (2 S,) = x @ W + b, W (d, 2 S): one agent's decoded path (encoding.affine), its
    points' x and y interleaved. A flat buffer the caller made: reshaping one here on
    every call cost two thirds of the decoding time."""
    for c in range(flat.shape[0]):
        flat[c] = b[c]
    for j in range(x.shape[0]):  # a row of W at a time: contiguous, so it vectorises
        xj = x[j]
        for c in range(flat.shape[0]):
            flat[c] += xj * W[j, c]


@compiled
def _decode(X, W, b, out):
    flat = out.reshape((out.shape[0], -1))
    for i in range(X.shape[0]):
        _affine_path(X[i], W, b, flat[i])


@compiled
def _fitness_of_positions(X, W, b, grid, bounds, weights, out):
    """Each agent's cost into ``out``; ``grid``, ``bounds`` and ``weights`` are Grid,
    Bounds and Weights or, as the wrappers pass them, plain tuples of their fields
    (_scoring)."""
    grid, bounds, weights = Grid(*grid), Bounds(*bounds), Weights(*weights)
    s = b.shape[0] // 2
    near = np.empty(grid.obstacles.shape[0], dtype=np.int64)
    terms = np.zeros((5, s))
    path = np.empty((s, 2))
    flat = path.reshape(-1)
    for i in range(X.shape[0]):
        _affine_path(X[i], W, b, flat)
        out[i] = _path_cost(path, grid, bounds, weights, near, terms)


@threaded
def _fitness_threaded(X, W, b, grid, bounds, weights, out, chunks):
    """_fitness_of_positions in ``chunks`` runs of agents, one per thread, each with
    scratch buffers of its own: every agent's cost is computed exactly as there."""
    grid, bounds, weights = Grid(*grid), Bounds(*bounds), Weights(*weights)
    n = X.shape[0]
    s = b.shape[0] // 2
    for c in prange(chunks):
        near = np.empty(grid.obstacles.shape[0], dtype=np.int64)
        terms = np.zeros((5, s))
        path = np.empty((s, 2))
        flat = path.reshape(-1)
        for i in range(c * n // chunks, (c + 1) * n // chunks):
            _affine_path(X[i], W, b, flat)
            out[i] = _path_cost(path, grid, bounds, weights, near, terms)


@compiled
def _fillets(P, radii, min_radius, reserve0, reserve1, tau, max_turn, paths, excess, radius,
             turn, lengths):
    """planner.fillets.FilletEncoding.corners for each row of P (n, k + 2, 2): legs,
    turns, arcs fitted to their legs, their samples, the radius shortfall and the
    samples' polyline length."""
    n, kk = P.shape[0], P.shape[1]
    k, m = kk - 2, tau.shape[0]
    ux, uy, length = np.empty(kk - 1), np.empty(kk - 1), np.empty(kk - 1)
    tangent, scale = np.empty(k), np.empty(k)
    for i in range(n):
        for j in range(kk - 1):
            dx, dy = P[i, j + 1, 0] - P[i, j, 0], P[i, j + 1, 1] - P[i, j, 1]
            d = math.sqrt(dx * dx + dy * dy)
            length[j] = d
            ux[j], uy[j] = (dx / d, dy / d) if d > 0.0 else (0.0, 0.0)
        for c in range(k):
            t = math.atan2(ux[c] * uy[c + 1] - uy[c] * ux[c + 1],
                           ux[c] * ux[c + 1] + uy[c] * uy[c + 1])
            turn[i, c] = t
            tangent[c] = radii[c] * math.tan(0.5 * min(abs(t), max_turn))
            scale[c] = 1.0
        # Each leg holds the tangent lengths of the arcs at both its ends.
        for j in range(kk - 1):
            need = (tangent[j - 1] if j >= 1 else 0.0) + (tangent[j] if j < k else 0.0)
            room = length[j] - (reserve0 if j == 0 else 0.0) - (reserve1 if j == kk - 2 else 0.0)
            room = max(room, 0.0)
            if need > room:
                fit = room / need
                if j >= 1:
                    scale[j - 1] = min(scale[j - 1], fit)
                if j < k:
                    scale[j] = min(scale[j], fit)
        total = 0.0
        paths[i, 0, 0], paths[i, 0, 1] = P[i, 0, 0], P[i, 0, 1]
        for c in range(k):
            t = turn[i, c]
            r = radii[c] * scale[c]
            radius[i, c] = r
            vx, vy = P[i, c + 1, 0], P[i, c + 1, 1]
            base = 1 + c * m
            if t == 0.0:
                for q in range(m):
                    paths[i, base + q, 0], paths[i, base + q, 1] = vx, vy
                continue
            if r < min_radius:
                total += min(min_radius / r - 1.0, 1e6) if r > 0.0 else 1e6
            tl = tangent[c] * scale[c]
            ax, ay = vx - tl * ux[c], vy - tl * uy[c]
            side = 1.0 if t > 0.0 else -1.0
            cx, cy = ax - side * r * uy[c], ay + side * r * ux[c]
            t0 = math.atan2(ay - cy, ax - cx)
            for q in range(m):
                a = t0 + t * tau[q]
                paths[i, base + q, 0] = cx + r * math.cos(a)
                paths[i, base + q, 1] = cy + r * math.sin(a)
        paths[i, 1 + k * m, 0], paths[i, 1 + k * m, 1] = P[i, kk - 1, 0], P[i, kk - 1, 1]
        excess[i] = total
        run = 0.0
        for q in range(1 + k * m):
            dx, dy = paths[i, q + 1, 0] - paths[i, q, 0], paths[i, q + 1, 1] - paths[i, q, 1]
            run += math.sqrt(dx * dx + dy * dy)
        lengths[i] = run


@compiled
def _fillet_costs(X, moves, base, start, goal, radii, min_radius, reserve0, reserve1, tau,
                  max_turn, grid, bounds, weights, out, excess, lengths):
    """planner.kernels.fillet_fitness: each wolf's corners, _fillets, then _path_cost
    (``grid``, ``bounds`` and ``weights`` as _fitness_of_positions takes them)."""
    grid, bounds, weights = Grid(*grid), Bounds(*bounds), Weights(*weights)
    k, m = base.shape[0], tau.shape[0]
    P = np.empty((1, k + 2, 2))
    path = np.empty((1, 2 + k * m, 2))
    radius, turn = np.empty((1, k)), np.empty((1, k))
    one_excess, one_length = np.empty(1), np.empty(1)
    near = np.empty(grid.obstacles.shape[0], dtype=np.int64)
    terms = np.zeros((5, path.shape[1]))
    P[0, 0, 0], P[0, 0, 1] = start[0], start[1]
    P[0, k + 1, 0], P[0, k + 1, 1] = goal[0], goal[1]
    for i in range(X.shape[0]):
        for c in range(k):
            px, py = base[c, 0], base[c, 1]
            for j in range(X.shape[1]):
                px += X[i, j] * moves[j, 2 * c]
                py += X[i, j] * moves[j, 2 * c + 1]
            P[0, c + 1, 0], P[0, c + 1, 1] = px, py
        _fillets(P, radii, min_radius, reserve0, reserve1, tau, max_turn, path, one_excess,
                 radius, turn, one_length)
        excess[i], lengths[i] = one_excess[0], one_length[0]
        out[i] = _path_cost(path[0], grid, bounds, weights, near, terms)


@inlined
def _block(a, lo, n):
    """a[lo:lo + n].sum() for n <= 128 as numpy adds it: eight lanes, then the rest."""
    if n < 8:
        res = 0.0
        for k in range(lo, lo + n):
            res += a[k]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    k, stop = lo + 8, lo + n - n % 8
    while k < stop:
        r0 += a[k]
        r1 += a[k + 1]
        r2 += a[k + 2]
        r3 += a[k + 3]
        r4 += a[k + 4]
        r5 += a[k + 5]
        r6 += a[k + 6]
        r7 += a[k + 7]
        k += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for j in range(k, lo + n):
        res += a[j]
    return res


@inlined
def _sum(a, lo, n):
    """a[lo:lo + n].sum() to the last bit as numpy adds (pairwise: halves cut at multiples
    of 8 down to blocks of at most 128), so that the fitness, and with it every comparison
    the optimiser makes, is the one the numpy implementation gave: same seed, same path.
    numba cannot call a recursive function from another kernel, so the halving runs on an
    explicit stack."""
    if n <= _BLOCK:
        return _block(a, lo, n)
    frame_lo = np.empty(64, dtype=np.int64)
    frame_n = np.empty(64, dtype=np.int64)
    split = np.zeros(64, dtype=np.bool_)
    values = np.empty(64)
    top, count = 0, 0
    frame_lo[0], frame_n[0] = lo, n
    while top >= 0:
        first, size = frame_lo[top], frame_n[top]
        if size <= _BLOCK:
            values[count] = _block(a, first, size)
            count += 1
            top -= 1
        elif split[top]:
            values[count - 2] += values[count - 1]  # left half + right half
            count -= 1
            split[top] = False
            top -= 1
        else:
            split[top] = True
            half = size // 2
            half -= half % 8
            frame_lo[top + 1], frame_n[top + 1] = first + half, size - half
            frame_lo[top + 2], frame_n[top + 2] = first, half
            split[top + 1] = split[top + 2] = False
            top += 2
    return values[0]


@inlined
def _menger(ax, ay, bx, by, cx, cy):
    """Menger curvature 4*area/(|ab||bc||ca|) of the triple a, b, c (0 when two coincide)."""
    abx, aby, bcx, bcy, cax, cay = bx - ax, by - ay, cx - bx, cy - by, ax - cx, ay - cy
    norms = (math.sqrt(abx * abx + aby * aby) * math.sqrt(bcx * bcx + bcy * bcy)
             * math.sqrt(cax * cax + cay * cay))
    if norms > 0.0:
        return 2.0 * abs(abx * bcy - aby * bcx) / norms
    return 0.0


@compiled
def _segment_stats(a, b, grid, depth, rim):
    near = np.empty(grid.obstacles.shape[0], dtype=np.int64)
    unbounded = Bounds(-math.inf, math.inf, -math.inf, math.inf)
    pair = np.empty((2, 2))
    terms = np.zeros((5, 2))
    for k in range(a.shape[0]):
        pair[0], pair[1] = a[k], b[k]
        _walk(pair, grid, unbounded, False, near, terms)
        depth[k], rim[k] = terms[1, 0], terms[2, 0]


@compiled
def _path_metrics(path, obstacles, x_min, x_max, y_min, y_max):
    """(length, smallest rim distance over every segment and disc, summed distance outside
    the bounds, largest curvature, bending energy) of one polyline."""
    s = path.shape[0]
    outside = max_kappa = 0.0
    nearest = math.inf
    ds_ = np.zeros(max(s - 1, 0))
    bend_ = np.zeros(max(s - 2, 0))
    qx = qy = 0.0
    px, py = path[0, 0], path[0, 1]
    outside += (max(0.0, x_min - px) + max(0.0, px - x_max)
                + max(0.0, y_min - py) + max(0.0, py - y_max))
    for k in range(s - 1):
        bx, by = path[k + 1, 0], path[k + 1, 1]
        dx, dy = bx - px, by - py
        ds_[k] = math.sqrt(dx * dx + dy * dy)
        outside += (max(0.0, x_min - bx) + max(0.0, bx - x_max)
                    + max(0.0, y_min - by) + max(0.0, by - y_max))
        if k > 0:
            kappa = _menger(qx, qy, px, py, bx, by)
            max_kappa = max(max_kappa, kappa)
            bend_[k - 1] = kappa * kappa * 0.5 * (ds_[k] + ds_[k - 1])
        qx, qy, px, py = px, py, bx, by
    for c0 in range(0, s - 1, _RUN):
        c1 = min(c0 + _RUN, s - 1)
        nearest = _nearest_rim(path, c0, c1, obstacles, nearest)
    return (_sum(ds_, 0, len(ds_)), nearest, outside, max_kappa, _sum(bend_, 0, len(bend_)))


@inlined
def _nearest_rim(path, c0, c1, obstacles, nearest):
    """min(nearest, every rim distance of the segments c0..c1 of ``path``): a disc whose
    centre is farther from the segments' bounding box than r + nearest cannot lower it."""
    lo_x = hi_x = path[c0, 0]
    lo_y = hi_y = path[c0, 1]
    for k in range(c0 + 1, c1 + 1):
        lo_x, hi_x = min(lo_x, path[k, 0]), max(hi_x, path[k, 0])
        lo_y, hi_y = min(lo_y, path[k, 1]), max(hi_y, path[k, 1])
    for j in range(obstacles.shape[0]):
        r = _radius(obstacles, j)
        lim = r + nearest
        if lim < 0.0 or _beyond(_box_gap2(lo_x, hi_x, lo_y, hi_y, obstacles, j), lim):
            continue
        for k in range(c0, c1):
            ax, ay = path[k, 0], path[k, 1]
            dx, dy = path[k + 1, 0] - ax, path[k + 1, 1] - ay
            len2 = dx * dx + dy * dy
            inv = 1.0 / len2 if len2 > 0.0 else 0.0
            rim = math.sqrt(_capsule2(ax, ay, dx, dy, inv, obstacles, j)) - r
            if rim < nearest:
                nearest = rim
    return nearest


@compiled
def _segment_point_distance(a, b, c, out):
    for k in range(a.shape[0]):
        ax, ay = a[k, 0], a[k, 1]
        dx, dy = b[k, 0] - ax, b[k, 1] - ay
        len2 = dx * dx + dy * dy
        inv = 1.0 / len2 if len2 > 0.0 else 0.0
        for j in range(c.shape[0]):
            out[j, k] = math.sqrt(_point_segment2(c[j, 0], c[j, 1], ax, ay, dx, dy, inv))


@compiled
def _segment_capsule_distance(a, b, obstacles, out):
    for k in range(a.shape[0]):
        ax, ay = a[k, 0], a[k, 1]
        dx, dy = b[k, 0] - ax, b[k, 1] - ay
        len2 = dx * dx + dy * dy
        inv = 1.0 / len2 if len2 > 0.0 else 0.0
        for j in range(obstacles.shape[0]):
            out[j, k] = math.sqrt(_capsule2(ax, ay, dx, dy, inv, obstacles, j))


@inlined
def _segment_at(a, b, k):
    """Segment k from a[k] to b[k]: its start, direction, squared length, 1 / that (0 for
    a point) and bounding box."""
    ax, ay = a[k, 0], a[k, 1]
    dx, dy = b[k, 0] - ax, b[k, 1] - ay
    len2 = dx * dx + dy * dy
    inv = 1.0 / len2 if len2 > 0.0 else 0.0
    return (ax, ay, dx, dy, len2, inv, min(ax, ax + dx), max(ax, ax + dx),
            min(ay, ay + dy), max(ay, ay + dy))


@inlined
def _clear_of_all(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, tol):
    """Whether the segment a -> a + d comes no more than ``tol`` inside any obstacle's rim."""
    for j in range(obstacles.shape[0]):
        if _enters(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, j, tol):
            return False
    return True


@compiled
def _segments_clear(a, b, obstacles, tol, out):
    for k in range(a.shape[0]):
        ax, ay, dx, dy, _, inv, lo_x, hi_x, lo_y, hi_y = _segment_at(a, b, k)
        out[k] = _clear_of_all(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, tol)


@inlined
def _enters(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, j, tol):
    """Whether the segment a -> a + d (bounding box lo, hi) comes more than ``tol`` inside
    obstacle row j's rim: _segments_clear's test."""
    lim = _radius(obstacles, j) - tol
    if lim <= 0.0 or _box_gap2(lo_x, hi_x, lo_y, hi_y, obstacles, j) >= lim * lim:
        return False
    return not math.sqrt(_capsule2(ax, ay, dx, dy, inv, obstacles, j)) \
        - _radius(obstacles, j) >= -tol


@compiled
def _segments_clear_indexed(a, b, grid, tol, out):
    """_segments_clear with each segment tested only against the obstacles that the index
    lists for it: cut into pieces of half-length at most the finest cell, each piece's
    cell lists every obstacle it comes near (see planner.spatial.GridIndex). A long
    segment's own cell, a coarse one, would list most of the map. Each listed obstacle is
    tested against the whole segment with _segments_clear's arithmetic, so the answer is
    the same bit for bit; one listed by several pieces is tested again, which costs less
    than remembering it. A segment of no finite length has no pieces: it meets every
    obstacle, as in _segments_clear."""
    obstacles, cell0, origin, columns, rows, bases, starts, members, _, _ = grid
    ox, oy = origin[0], origin[1]
    single = len(columns) == 1 and columns[0] == 1 and rows[0] == 1
    for k in range(a.shape[0]):
        ax, ay, dx, dy, len2, inv, lo_x, hi_x, lo_y, hi_y = _segment_at(a, b, k)
        if single or not len2 < math.inf:
            out[k] = _clear_of_all(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, tol)
            continue
        clear = True
        pieces = max(1, int(math.ceil(math.sqrt(len2) / (2.0 * cell0))))
        if pieces > obstacles.shape[0]:
            # More pieces than obstacles: every obstacle, tested once each, is the same
            # answer for less, and bounds the work of a segment far longer than the map.
            out[k] = _clear_of_all(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, tol)
            continue
        px, py = dx / pieces, dy / pieces
        piece2 = px * px + py * py
        for p in range(pieces):
            cell = _cell(ax + p * px, ay + p * py, px, py, piece2, cell0, ox, oy, columns, rows,
                         bases)
            for m in range(starts[cell], starts[cell + 1]):
                if _enters(ax, ay, dx, dy, inv, lo_x, hi_x, lo_y, hi_y, obstacles, members[m],
                           tol):
                    clear = False
                    break
            if not clear:
                break
        out[k] = clear


@compiled
def _polyline_gaps(line, grid, gap):
    """gap[j] = the least distance from the polyline's segments to obstacle j's segment,
    over the segments whose index cell lists j (inf where none does)."""
    obstacles, cell0, origin, columns, rows, bases, starts, members, _, _ = grid
    ox, oy = origin[0], origin[1]
    gap[:] = math.inf
    for k in range(line.shape[0] - 1):
        ax, ay = line[k, 0], line[k, 1]
        dx, dy = line[k + 1, 0] - ax, line[k + 1, 1] - ay
        len2 = dx * dx + dy * dy
        inv = 1.0 / len2 if len2 > 0.0 else 0.0
        cell = _cell(ax, ay, dx, dy, len2, cell0, ox, oy, columns, rows, bases)
        for m in range(starts[cell], starts[cell + 1]):
            j = members[m]
            d = math.sqrt(_capsule2(ax, ay, dx, dy, inv, obstacles, j))
            if d < gap[j]:
                gap[j] = d


@compiled
def _segment_capsule_distance_near(a, b, grid, out):
    """_segment_capsule_distance for the obstacles each segment's index cell lists; out
    holds inf elsewhere."""
    obstacles, cell0, origin, columns, rows, bases, starts, members, _, _ = grid
    ox, oy = origin[0], origin[1]
    out[:] = math.inf
    for k in range(a.shape[0]):
        ax, ay = a[k, 0], a[k, 1]
        dx, dy = b[k, 0] - ax, b[k, 1] - ay
        len2 = dx * dx + dy * dy
        inv = 1.0 / len2 if len2 > 0.0 else 0.0
        cell = _cell(ax, ay, dx, dy, len2, cell0, ox, oy, columns, rows, bases)
        for m in range(starts[cell], starts[cell + 1]):
            j = members[m]
            out[j, k] = math.sqrt(_capsule2(ax, ay, dx, dy, inv, obstacles, j))


@inlined
def _on_arc(x, y, cx, cy, t0, sweep):
    """Whether the direction from the centre to (x, y) lies on the arc t0 .. t0 + sweep."""
    return (math.atan2(y - cy, x - cx) - t0) % (2.0 * math.pi) <= sweep


@inlined
def _arc_capsule2(cx, cy, R, t0, sweep, obstacles, j):
    """Squared distance from the arc of (cx, cy, R) from angle t0 counter-clockwise by
    ``sweep`` to obstacle row j's segment: the least of the candidates where the distance
    between a circular arc and a segment can be smallest (arc ends to the segment, segment
    ends to the arc, a crossing, the circle's point nearest the segment's line)."""
    qx, qy, ex, ey, einv, _ = _row(obstacles, j)
    best = math.inf
    for angle in (t0, t0 + sweep):
        px, py = cx + R * math.cos(angle), cy + R * math.sin(angle)
        best = min(best, _point_segment2(px, py, qx, qy, ex, ey, einv))
    for s in (0.0, 1.0):
        px, py = qx + s * ex, qy + s * ey
        if _on_arc(px, py, cx, cy, t0, sweep):
            gap = math.sqrt((px - cx) ** 2 + (py - cy) ** 2) - R
            best = min(best, gap * gap)
        if ex == 0.0 and ey == 0.0:
            return best
    t = ((cx - qx) * ex + (cy - qy) * ey) * einv
    fx, fy = qx + t * ex, qy + t * ey
    h = math.sqrt((fx - cx) ** 2 + (fy - cy) ** 2)
    if h >= R:
        if 0.0 <= t <= 1.0 and _on_arc(fx, fy, cx, cy, t0, sweep):
            best = min(best, (h - R) ** 2)
    else:
        half = math.sqrt((R * R - h * h) * einv)
        for u in (t - half, t + half):
            if 0.0 <= u <= 1.0 and _on_arc(qx + u * ex, qy + u * ey, cx, cy, t0, sweep):
                return 0.0
    return best


@inlined
def _arc_enters(cx, cy, R, t0, sweep, obstacles, j, tol):
    """Whether the arc comes more than ``tol`` inside obstacle row j's rim (its circle's
    bounding box tested first)."""
    lim = _radius(obstacles, j) - tol
    if lim <= 0.0 or _box_gap2(cx - R, cx + R, cy - R, cy + R, obstacles, j) >= lim * lim:
        return False
    return not math.sqrt(_arc_capsule2(cx, cy, R, t0, sweep, obstacles, j)) \
        - _radius(obstacles, j) >= -tol


@compiled
def _arcs_clear(arcs, obstacles, tol, out):
    for k in range(arcs.shape[0]):
        cx, cy, R, t0, sweep = arcs[k, 0], arcs[k, 1], arcs[k, 2], arcs[k, 3], arcs[k, 4]
        clear = True
        for j in range(obstacles.shape[0]):
            if _arc_enters(cx, cy, R, t0, sweep, obstacles, j, tol):
                clear = False
                break
        out[k] = clear


@compiled
def _arcs_clear_indexed(arcs, grid, tol, out):
    """_arcs_clear for the obstacles the index lists near each arc's whole circle: the cell
    of its bounding box's diagonal (half-length R sqrt 2 from the centre) lists every
    obstacle within R of the centre's cell. Same test, same order within a cell."""
    obstacles, cell0, origin, columns, rows, bases, starts, members, _, _ = grid
    ox, oy = origin[0], origin[1]
    for k in range(arcs.shape[0]):
        cx, cy, R, t0, sweep = arcs[k, 0], arcs[k, 1], arcs[k, 2], arcs[k, 3], arcs[k, 4]
        cell = _cell(cx - R, cy - R, 2.0 * R, 2.0 * R, 8.0 * R * R, cell0, ox, oy, columns,
                     rows, bases)
        clear = True
        for m in range(starts[cell], starts[cell + 1]):
            if _arc_enters(cx, cy, R, t0, sweep, obstacles, members[m], tol):
                clear = False
                break
        out[k] = clear


@compiled
def _bounds_reach(points, dirs, x_min, x_max, y_min, y_max, cap, out):
    """Per point p and unit direction d: the least t in [0, cap] at which p + t d leaves the
    bounds, in numpy's arithmetic: np.maximum and np.minimum keep a NaN, and of two zeros
    take the second."""
    for k in range(points.shape[0]):
        reach = cap
        for axis in range(2):
            lo, hi = (x_min, x_max) if axis == 0 else (y_min, y_max)
            d, p = dirs[k, axis], points[k, axis]
            t = (hi - p) / d if d > 0.0 else ((lo - p) / d if d < 0.0 else math.inf)
            t = t if t > 0.0 or math.isnan(t) else 0.0
            reach = reach if reach < t or math.isnan(reach) else t
        out[k] = reach


@compiled
def _ray_entries(points, dirs, obstacles, cap, out):
    """Per point p and unit direction d: the least t in [0, cap] at which p + t d is within
    some obstacle's radius of its segment (cap if none); 0 where p already is."""
    for k in range(points.shape[0]):
        px, py, dx, dy = points[k, 0], points[k, 1], dirs[k, 0], dirs[k, 1]
        best = cap
        lo_x, hi_x = min(px, px + cap * dx), max(px, px + cap * dx)
        lo_y, hi_y = min(py, py + cap * dy), max(py, py + cap * dy)
        for j in range(obstacles.shape[0]):
            r = _radius(obstacles, j)
            if _box_gap2(lo_x, hi_x, lo_y, hi_y, obstacles, j) > r * r:
                continue
            ax, ay, ex, ey, einv, _ = _row(obstacles, j)
            if _point_segment2(px, py, ax, ay, ex, ey, einv) <= r * r:
                best = 0.0
                break
            for cx, cy in ((ax, ay), (ax + ex, ay + ey)):
                wx, wy = px - cx, py - cy
                half = wx * dx + wy * dy
                disc = half * half - (wx * wx + wy * wy - r * r)
                if disc >= 0.0:
                    t = -half - math.sqrt(disc)
                    if 0.0 <= t < best:
                        best = t
            length = math.sqrt(ex * ex + ey * ey)
            if length > 0.0:
                ux, uy = ex / length, ey / length
                denom = dx * uy - dy * ux
                if denom != 0.0:
                    for side in (-1.0, 1.0):
                        qx, qy = ax - side * r * uy - px, ay + side * r * ux - py
                        t = (qx * uy - qy * ux) / denom
                        along = (qx * dy - qy * dx) / denom
                        if 0.0 <= t < best and 0.0 <= along <= length:
                            best = t
        out[k] = best


@inlined
def _clear_of_owners(px, py, owners, i, obstacles, tol):
    """Whether (px, py) keeps to ``tol`` clear of the obstacle rows owners[i, :]."""
    for m in range(owners.shape[1]):
        j = owners[i, m]
        if j < 0:
            continue
        qx, qy, ex, ey, einv, _ = _row(obstacles, j)
        d2 = _point_segment2(px, py, qx, qy, ex, ey, einv)
        if not math.sqrt(d2) - _radius(obstacles, j) >= -tol:
            return False
    return True


@compiled
def _points_clear_of(points, owners, obstacles, tol, out):
    """Per point k: whether it keeps to ``tol`` clear of the obstacle rows owners[k, :]
    (-1: none)."""
    for k in range(points.shape[0]):
        out[k] = _clear_of_owners(points[k, 0], points[k, 1], owners, k, obstacles, tol)


@compiled
def _pair_tangents(circles, owners, obstacles, x_min, x_max, y_min, y_max, tol, fresh,
                   out_a, out_b, out_i, out_j, out_kind):
    """The outer, then inner, tangent segments of every pair i < j of circles, one of them
    ``fresh``, whose ends lie inside the bounds and clear of each end circle's own
    obstacles; all counted, and the first as many as the outputs hold written out with
    their kind (2 x inner + 0 for the left side, 1 for the right). The order is numpy's:
    by kind, then pair."""
    m = circles.shape[0]
    count = 0
    for inner in range(2):
        for side in (1.0, -1.0):
            for i in range(m):
                cx, cy, ri = circles[i, 0], circles[i, 1], circles[i, 2]
                for j in range(i + 1, m):
                    if not (fresh[i] or fresh[j]):
                        continue
                    dx, dy = circles[j, 0] - cx, circles[j, 1] - cy
                    rj = circles[j, 2]
                    dist = math.sqrt(dx * dx + dy * dy)
                    rsum = ri + rj if inner == 1 else ri - rj
                    if not dist > abs(rsum) + tol:
                        continue
                    ux, uy = dx / dist, dy / dist
                    c = rsum / dist
                    s = math.sqrt(max(1.0 - c * c, 0.0))
                    nx, ny = c * ux + side * (s * -uy), c * uy + side * (s * ux)
                    ax, ay = cx + ri * nx, cy + ri * ny
                    sign = -1.0 if inner == 1 else 1.0
                    bx, by = circles[j, 0] + sign * rj * nx, circles[j, 1] + sign * rj * ny
                    if not (x_min - tol <= ax <= x_max + tol and y_min - tol <= ay <= y_max + tol
                            and x_min - tol <= bx <= x_max + tol
                            and y_min - tol <= by <= y_max + tol):
                        continue
                    if not (_clear_of_owners(ax, ay, owners, i, obstacles, tol)
                            and _clear_of_owners(bx, by, owners, j, obstacles, tol)):
                        continue
                    if count < out_i.shape[0]:
                        out_a[count, 0], out_a[count, 1] = ax, ay
                        out_b[count, 0], out_b[count, 1] = bx, by
                        out_i[count], out_j[count] = i, j
                        out_kind[count] = 2 * inner + (0 if side > 0.0 else 1)
                    count += 1
    return count


# Arcs of a rim narrower than this (radians) are not counted as covering it: near a tangency
# acos loses the digits that would say whether two arcs overlap.
_MIN_ARC = 1e-6
_ARC_SLACK = 1e-9
# A rim that this many other discs cross without covering it is kept: the test's time is
# then at most this many arcs per disc, however many discs overlap.
_MAX_ARCS = 1024


@inlined
def _add_arc(starts, ends, count, centre, half):
    """Append the open arc (centre - half, centre + half), narrowed by _ARC_SLACK, as its
    start in [0, 2 pi) and its end; returns the new count."""
    half -= _ARC_SLACK
    if half < _MIN_ARC:
        return count
    s = (centre - half) % (2.0 * math.pi)
    starts[count], ends[count] = s, s + 2.0 * half
    return count + 1


@inlined
def _arcs_cover(starts, ends, count):
    """Whether the open arcs (starts[k], ends[k]) cover the whole circle."""
    if count == 0:
        return False
    full = 2.0 * math.pi
    reach = -1.0  # how far past 0 the arcs that wrap round cover
    for k in range(count):
        if ends[k] >= starts[k] + full:
            return True
        if ends[k] > full:
            reach = max(reach, ends[k] - full)
    if reach <= 0.0:
        return False
    order = np.argsort(starts[:count])
    for k in order:
        if starts[k] >= reach:
            return False
        reach = max(reach, ends[k])
    return reach > full


@compiled
def _covered_discs(discs, reach, x_min, x_max, y_min, y_max, slack, out):
    """Per disc i of ``discs`` (sorted by left end x - r): whether the other discs hold it,
    or their insides (shrunk by ``slack``) and the outside of the bounds hold its whole rim.
    No disc reaches more than ``reach`` (its diameter) right of its left end."""
    n = discs.shape[0]
    lefts = discs[:, 0] - discs[:, 2]
    starts, ends = np.empty(n + 4), np.empty(n + 4)
    for i in range(n):
        x, y, r = discs[i, 0], discs[i, 1], discs[i, 2]
        count = 0
        # The rim beyond each side of the bounds (by more than slack): an arc round the
        # side's outward normal, of half-width pi - acos(how far the centre lies beyond the
        # side, in radii).
        for centre, limit in ((math.pi, (x_min - slack - x) / r), (0.0, (x - x_max - slack) / r),
                              (1.5 * math.pi, (y_min - slack - y) / r),
                              (0.5 * math.pi, (y - y_max - slack) / r)):
            if limit >= 1.0:
                out[i] = True
                break
            if limit > -1.0:
                count = _add_arc(starts, ends, count, centre, math.pi - math.acos(limit))
        if out[i]:
            continue
        test_at = 8
        first = np.searchsorted(lefts, x - r - reach)
        last = np.searchsorted(lefts, x + r, side="right")
        # Nearest in the order first: a disc's cover is most often its neighbours.
        for step in range(1, 2 * max(i - first, last - 1 - i) + 1):
            j = i + (step + 1) // 2 if step % 2 else i - step // 2
            if j < first or j >= last:
                continue
            xj, yj, rj = discs[j, 0], discs[j, 1], discs[j, 2]
            dx, dy = xj - x, yj - y
            if abs(dy) >= r + rj or abs(dx) >= r + rj:
                continue
            d = math.sqrt(dx * dx + dy * dy)
            # Inside j; of two equal discs the later one goes.
            if d + r <= rj and (r < rj or j < i):
                out[i] = True
                break
            rj -= slack
            if rj <= 0.0 or d >= r + rj or d + rj <= r:
                continue
            cos_half = (r * r + d * d - rj * rj) / (2.0 * r * d)
            count = _add_arc(starts, ends, count, math.atan2(dy, dx),
                             math.acos(min(1.0, max(-1.0, cos_half))))
            if count >= test_at:
                if _arcs_cover(starts, ends, count):
                    out[i] = True
                    break
                if count >= _MAX_ARCS:  # bounded work: such a disc stays
                    break
                test_at *= 2
        if not out[i]:
            out[i] = _arcs_cover(starts, ends, count)


def _points(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def kernel_rows(obstacles: np.ndarray) -> np.ndarray:
    """Obstacles as the kernels read them, from discs (m, 3: x, y, r) or capsules (m, 5:
    ax, ay, bx, by, r): disc rows (m, 3) if every one is a disc, else (m, 6) rows ax, ay,
    ex, ey, 1 / |e|^2 (0 for a disc), r."""
    o = _points(obstacles)
    o = o.reshape(-1, o.shape[-1] if o.size else 3)
    return o if o.shape[1] == 3 else _capsule_rows(o)


@compiled
def _capsule_rows(o):
    """kernel_rows of capsules (m, 5), in one pass: the route searches convert a scene's
    capsules some thirty times per plan."""
    m = o.shape[0]
    discs = True
    for i in range(m):
        if o[i, 0] != o[i, 2] or o[i, 1] != o[i, 3]:
            discs = False
            break
    if discs:
        rows = np.empty((m, 3))
        for i in range(m):
            rows[i, 0], rows[i, 1], rows[i, 2] = o[i, 0], o[i, 1], o[i, 4]
        return rows
    rows = np.zeros((m, 6))
    for i in range(m):
        ex, ey = o[i, 2] - o[i, 0], o[i, 3] - o[i, 1]
        len2 = ex ** 2 + ey ** 2
        rows[i, AX], rows[i, AY], rows[i, RADIUS] = o[i, 0], o[i, 1], o[i, 4]
        rows[i, EX], rows[i, EY] = ex, ey
        rows[i, EINV] = 1.0 / len2 if len2 > 0.0 else 0.0
    return rows


def _grid(index) -> Grid:
    """A planner.spatial.GridIndex's arrays, typed as the kernels take them."""
    return Grid(index.rows, float(index.cell0), index.origin, index.columns,
                index.rows_per_level, index.bases, index.starts, index.members,
                float(index.reach), int(index.units))


def _cost_terms(bounds: tuple[float, float, float, float], flat: bool, penalty_weight: float,
                smoothness_weight: float, safety_weight: float,
                safety_margin: float) -> tuple[Bounds, Weights]:
    return (Bounds(*(float(v) for v in bounds)),
            Weights(bool(flat), float(penalty_weight), float(smoothness_weight),
                    float(safety_weight), float(safety_margin)))


def fitness_function(W: np.ndarray, b: np.ndarray, grid,
                     bounds: tuple[float, float, float, float], flat: bool,
                     penalty_weight: float, smoothness_weight: float, safety_weight: float,
                     safety_margin: float, threads: int = 1) -> Callable[[np.ndarray], np.ndarray]:
    """The cost of each path X @ W + b (decode's) of a population X (n, d) against a
    planner.spatial.GridIndex, (n,), one path at a time: no array of the population's
    paths is made; on ``threads`` threads (see _chunks), each path's cost the same. The
    arguments are converted once here, not on every call (the optimiser calls it once per
    iteration)."""
    fixed = (W, b, *_scoring(grid, bounds, flat, penalty_weight, smoothness_weight,
                             safety_weight, safety_margin))
    segments = b.shape[0] // 2 - 1

    def cost(X: np.ndarray) -> np.ndarray:
        if not (X.ndim == 2 and X.dtype == np.float64 and X.flags.c_contiguous):
            X = _points(np.atleast_2d(X))
        out = np.empty(X.shape[0])
        chunks = _chunks(threads, X.shape[0] * segments)
        if chunks > 1:
            _fitness_threaded(X, *fixed, out, chunks)
        else:
            _fitness_of_positions(X, *fixed, out)
        return out

    return cost


def _scoring(grid, bounds: tuple[float, float, float, float], flat: bool,
             penalty_weight: float, smoothness_weight: float, safety_weight: float,
             safety_margin: float) -> tuple[tuple, tuple, tuple]:
    """The scoring kernels' Grid, Bounds and Weights, as plain tuples: numba types a named
    tuple argument in Python on every call, 2 us (as long as scoring three agents), and a
    plain one in C; the kernels name the fields again."""
    terms = _cost_terms(bounds, flat, penalty_weight, smoothness_weight, safety_weight,
                        safety_margin)
    return tuple(_grid(grid)), *(tuple(t) for t in terms)


def _chunks(threads: int, work: int) -> int:
    """How many runs of agents a fitness call of ``work`` path segments (agents x segments
    a path) is split into, given ``threads``: 1 below THREADED_SEGMENTS, and 1 off the
    main thread, since workqueue, the threading layer numba falls back to without TBB or
    OpenMP, must not be entered by two threads at once. Only a plan given more than one
    thread starts numba's thread pool, whose OpenMP layer a fork() after it kills."""
    if (threads <= 1 or work < THREADED_SEGMENTS
            or threading.current_thread() is not threading.main_thread()):
        return 1
    return threads


def fillet_fitness(base: np.ndarray, moves: np.ndarray, start: np.ndarray, goal: np.ndarray,
                   radii: np.ndarray, min_radius: float, reserve: tuple[float, float],
                   tau: np.ndarray, max_turn: float, grid,
                   bounds: tuple[float, float, float, float], flat: bool, penalty_weight: float,
                   smoothness_weight: float, safety_weight: float, safety_margin: float
                   ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A fillet encoding's corners (``base`` moved by X @ ``moves`` between ``start`` and
    ``goal``), their arcs and fitness_function's cost, in one compiled pass per population:
    X (n, d) -> (cost, radius shortfall, polyline length), each (n,)."""
    fixed = (_points(moves), _points(base), _points(start), _points(goal), _points(radii),
             float(min_radius), float(reserve[0]), float(reserve[1]), _points(tau),
             float(max_turn), *_scoring(grid, bounds, flat, penalty_weight, smoothness_weight,
                                        safety_weight, safety_margin))

    def cost(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X = _points(np.atleast_2d(X))
        out, excess, lengths = np.empty(X.shape[0]), np.empty(X.shape[0]), np.empty(X.shape[0])
        _fillet_costs(X, *fixed, out, excess, lengths)
        return out, excess, lengths

    return cost


def fillets(P: np.ndarray, radii: np.ndarray, min_radius: float, reserve: tuple[float, float],
            tau: np.ndarray, max_turn: float) -> tuple[np.ndarray, ...]:
    """(paths (n, 2 + k m, 2), excess (n,), radius (n, k), turn (n, k), length (n,)) of
    the fillet corners P (n, k + 2, 2): see planner.fillets."""
    P = _points(P)
    n, k, m = P.shape[0], P.shape[1] - 2, len(tau)
    paths, excess, lengths = np.empty((n, 2 + k * m, 2)), np.empty(n), np.empty(n)
    radius, turn = np.empty((n, k)), np.empty((n, k))
    _fillets(P, _points(radii), float(min_radius), float(reserve[0]), float(reserve[1]),
             _points(tau), float(max_turn), paths, excess, radius, turn, lengths)
    return paths, excess, radius, turn, lengths


def decode(X: np.ndarray, W: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Paths X @ W + b as (n, S, 2), added up in the order fitness_function scores them."""
    X = _points(np.atleast_2d(X))
    out = np.empty((X.shape[0], b.shape[0] // 2, 2))
    _decode(X, W, b, out)
    return out


def segment_stats(a: np.ndarray, b: np.ndarray, grid) -> tuple[np.ndarray, np.ndarray]:
    """Per segment a -> b (shape (..., 2)): summed depth and nearest rim (see _walk)."""
    shape = np.shape(a)[:-1]
    a2, b2 = _points(a).reshape(-1, 2), _points(b).reshape(-1, 2)
    depth, rim = np.empty(len(a2)), np.empty(len(a2))
    _segment_stats(a2, b2, _grid(grid), depth, rim)
    return depth.reshape(shape), rim.reshape(shape)


def path_metrics(path: np.ndarray, obstacles: np.ndarray,
                 bounds: tuple[float, float, float, float]) -> tuple[float, ...]:
    """(length, min rim distance, summed outside distance, max curvature, bending energy)
    of one polyline (S, 2) against every obstacle (discs (m, 3) or capsules (m, 5));
    memory O(S)."""
    x_min, x_max, y_min, y_max = (float(v) for v in bounds)
    return _path_metrics(_points(path), kernel_rows(obstacles), x_min, x_max, y_min, y_max)


def segment_point_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from each point c (m, 2) to each segment a -> b (..., 2): shape (m, ...)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    shape = a.shape[:-1]
    a2, b2 = _points(a).reshape(-1, 2), _points(b).reshape(-1, 2)
    c2 = _points(c).reshape(-1, 2)
    out = np.empty((len(c2), len(a2)))
    _segment_point_distance(a2, b2, c2, out)
    return out.reshape((len(c2), *shape))


def segment_capsule_distance(a: np.ndarray, b: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Distance from each obstacle's segment (discs (m, 3): their centre; capsules (m, 5))
    to each segment a -> b (..., 2), radii not subtracted: shape (m, ...)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    shape = a.shape[:-1]
    a2, b2 = _points(a).reshape(-1, 2), _points(b).reshape(-1, 2)
    rows = kernel_rows(obstacles)
    out = np.empty((len(rows), len(a2)))
    _segment_capsule_distance(a2, b2, rows, out)
    return out.reshape((len(rows), *shape))


def segment_capsule_distance_near(a: np.ndarray, b: np.ndarray, index) -> np.ndarray:
    """segment_capsule_distance against the obstacles of a planner.spatial index, shape
    (obstacles, segments): the same distance wherever it is below the obstacle's radius +
    the index's reach, at least that (perhaps inf) elsewhere; the cost follows the
    obstacles near each segment."""
    a2, b2 = _points(a).reshape(-1, 2), _points(b).reshape(-1, 2)
    out = np.empty((index.count, len(a2)))
    _segment_capsule_distance_near(a2, b2, _grid(index.grid), out)
    return out


def segments_clear(a: np.ndarray, b: np.ndarray, obstacles: np.ndarray,
                   tol: float = 0.0) -> np.ndarray:
    """Per segment a -> b (n, 2): whether every obstacle (discs (m, 3) or capsules (m, 5))
    has its rim at most ``tol`` inside the segment's distance, in memory O(n); the scan of
    a segment stops at the first obstacle it enters."""
    a2, b2 = _points(a).reshape(-1, 2), _points(b).reshape(-1, 2)
    out = np.empty(len(a2), dtype=np.bool_)
    _segments_clear(a2, b2, kernel_rows(obstacles), float(tol), out)
    return out


def segments_clear_indexed(a: np.ndarray, b: np.ndarray, index, tol: float = 0.0) -> np.ndarray:
    """segments_clear against the obstacles of a planner.spatial index (built with reach 0
    or more; ``tol`` >= 0), the same answer at a cost that follows the obstacles near each
    segment rather than all of them."""
    a2, b2 = _points(a).reshape(-1, 2), _points(b).reshape(-1, 2)
    out = np.empty(len(a2), dtype=np.bool_)
    _segments_clear_indexed(a2, b2, _grid(index.grid), float(tol), out)
    return out


def polyline_gaps(line: np.ndarray, index) -> np.ndarray:
    """Per obstacle of a planner.spatial index: the distance from the polyline ``line``
    (two vertices or more) to its segment (radius not subtracted), as
    segment_capsule_distance's least over the segments, where that is below its radius +
    the index's reach, and at least that (perhaps inf) elsewhere."""
    gap = np.empty(index.count)
    _polyline_gaps(_points(line).reshape(-1, 2), _grid(index.grid), gap)
    return gap


def arcs_clear(arcs: np.ndarray, obstacles: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Per arc (n, 5: centre x, y, radius, start angle, counter-clockwise sweep >= 0):
    whether every obstacle's rim stays at most ``tol`` inside the arc's distance to it.
    The planner calls arcs_clear_indexed; this, every arc against every obstacle, is its
    oracle in the tests."""
    out = np.empty(len(arcs), dtype=np.bool_)
    _arcs_clear(_points(arcs).reshape(-1, 5), kernel_rows(obstacles), float(tol), out)
    return out


def arcs_clear_indexed(arcs: np.ndarray, index, tol: float = 0.0) -> np.ndarray:
    """arcs_clear against the obstacles of a planner.spatial index (reach 0 or more;
    ``tol`` >= 0): the same answer, each arc tested only against the obstacles near it."""
    out = np.empty(len(arcs), dtype=np.bool_)
    _arcs_clear_indexed(_points(arcs).reshape(-1, 5), _grid(index.grid), float(tol), out)
    return out


def ray_entries(points: np.ndarray, directions: np.ndarray, obstacles: np.ndarray,
                cap: float) -> np.ndarray:
    """How far each point may move along its unit direction, at most ``cap``, before it comes
    within an obstacle's radius (discs (m, 3) or capsules (m, 5)); 0 for a point already
    there."""
    p, d = _points(points).reshape(-1, 2), _points(directions).reshape(-1, 2)
    out = np.empty(len(p))
    _ray_entries(p, d, kernel_rows(obstacles), float(cap), out)
    return out


def bounds_reach(points: np.ndarray, directions: np.ndarray,
                 bounds: tuple[float, float, float, float], cap: float) -> np.ndarray:
    """How far each point may move along its direction, at most ``cap``, before it leaves
    the bounds (x_min, x_max, y_min, y_max)."""
    p, d = _points(points).reshape(-1, 2), _points(directions).reshape(-1, 2)
    out = np.empty(len(p))
    _bounds_reach(p, d, *(float(v) for v in bounds), float(cap), out)
    return out


def points_clear_of(points: np.ndarray, owners: np.ndarray, obstacles: np.ndarray,
                    tol: float = 0.0) -> np.ndarray:
    """Per point (n, 2): whether it keeps clear, to ``tol``, of each obstacle its row of
    ``owners`` (n, k) names (-1: none)."""
    out = np.empty(len(points), dtype=np.bool_)
    _points_clear_of(_points(points).reshape(-1, 2),
                     np.ascontiguousarray(owners, dtype=np.int64).reshape(len(out), -1),
                     kernel_rows(obstacles), float(tol), out)
    return out


# Tangent rows pair_tangents fills in one pass (48 MB); more are counted, then filled again.
MAX_TANGENT_ROWS = 1_000_000


def pair_tangents(circles: np.ndarray, owners: np.ndarray, obstacles: np.ndarray,
                  bounds: tuple[float, float, float, float], tol: float,
                  fresh: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """The tangent segments between every two circles (x, y, r), or every two of which one
    is ``fresh`` (a mask), that leave both clear of their own obstacles (``owners``
    (circles, k) rows of ``obstacles``, -1: none) and stay in the bounds: (a, b, circle of
    a, circle of b, kind: 0-1 outer, 2-3 inner), outer tangents first."""
    circles = _points(circles).reshape(-1, 3)
    owners = np.ascontiguousarray(owners, dtype=np.int64).reshape(len(circles), -1)
    fresh = np.ones(len(circles), np.bool_) if fresh is None else np.asarray(fresh, np.bool_)
    rows = kernel_rows(obstacles)
    box = tuple(float(v) for v in bounds)
    m = len(circles)
    # Four tangents per pair at most, but most ends lie inside their own obstacles: one
    # pass usually holds them all, and memory stays at the larger of the buffer and what
    # is kept.
    rows_held = min(2 * m * (m - 1), MAX_TANGENT_ROWS)
    while True:
        a, b = np.empty((rows_held, 2)), np.empty((rows_held, 2))
        i, j = np.empty(rows_held, np.int64), np.empty(rows_held, np.int64)
        kind = np.empty(rows_held, np.int64)
        count = _pair_tangents(circles, owners, rows, *box, float(tol), fresh, a, b, i, j, kind)
        if count <= rows_held:
            return a[:count], b[:count], i[:count], j[:count], kind[:count]
        rows_held = count


def covered_discs(discs: np.ndarray, bounds: tuple[float, float, float, float],
                  slack: float) -> np.ndarray:
    """Which discs (x, y, r) no path inside ``bounds`` from a point outside every disc can
    meet: each lies inside another disc (of two equal ones, the later), or its whole rim
    lies outside the bounds or more than ``slack`` inside other discs. Dropping them all
    leaves the free space round that point as it was (docs/maps.md says why)."""
    discs = _points(discs).reshape(-1, 3)
    if len(discs) == 0:
        return np.zeros(0, bool)
    order = np.argsort(discs[:, 0] - discs[:, 2], kind="stable")
    covered = np.zeros(len(discs), np.bool_)
    _covered_discs(np.ascontiguousarray(discs[order]), 2.0 * float(discs[:, 2].max()),
                   *(float(v) for v in bounds), float(slack), covered)
    out = np.empty_like(covered)
    out[order] = covered
    return out


def warm_up(grid) -> None:
    """Compile (or load from the cache) every kernel for the argument types the wrappers
    pass, so that no request pays for compilation; ``grid`` is any planner.spatial index
    (built by the caller: the index is built on these kernels, not the other way)."""
    paths = np.linspace([0.0, 0.0], [1.0, 1.0], 4)[None]
    W, b = np.zeros((1, 8)), paths.reshape(-1).copy()
    fitness_function(W, b, grid, (0.0, 1.0, 0.0, 1.0), False, 1.0, 1.0, 1.0, 0.01)(
        np.zeros((2, 1)))
    # Compiled (or loaded) by its signature, not run: running it starts numba's threads.
    threaded = (np.zeros((2, 1)), W, b, *_scoring(grid, (0.0, 1.0, 0.0, 1.0), False, 1.0, 1.0,
                                                  1.0, 0.01), np.empty(2), 2)
    _fitness_threaded.compile(tuple(numba.typeof(a) for a in threaded))
    decode(np.zeros((2, 1)), W, b)
    fillets(np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]]), np.ones(1), 1.0, (0.0, 0.0),
            np.linspace(0.0, 1.0, 3), 3.0)
    fillet_fitness(np.array([[1.0, 0.0]]), np.eye(2), np.zeros(2), np.ones(2), np.ones(1), 1.0,
                   (0.0, 0.0), np.linspace(0.0, 1.0, 3), 3.0, grid, (0.0, 1.0, 0.0, 1.0), False,
                   1.0, 1.0, 1.0, 0.01)(np.zeros((2, 2)))
    segment_stats(paths[0, :-1], paths[0, 1:], grid)
    path_metrics(paths[0], grid.obstacles, (0.0, 1.0, 0.0, 1.0))
    segment_point_distance(paths[0, :-1], paths[0, 1:], grid.obstacles[:, :2])
    segment_capsule_distance(paths[0, :-1], paths[0, 1:], grid.obstacles)
    segments_clear(paths[0, :-1], paths[0, 1:], grid.obstacles)
    segments_clear_indexed(paths[0, :-1], paths[0, 1:], grid)
    polyline_gaps(paths[0], grid)
    segment_capsule_distance_near(paths[0, :-1], paths[0, 1:], grid)
    kernel_rows(np.zeros((1, 5)))
    arcs_clear_indexed(np.array([[0.0, 0.0, 1.0, 0.0, 1.0]]), grid)
    ray_entries(paths[0], paths[0], grid.obstacles, 1.0)
    bounds_reach(paths[0], paths[0], (0.0, 1.0, 0.0, 1.0), 1.0)
    points_clear_of(paths[0], np.zeros((len(paths[0]), 1), dtype=np.int64), grid.obstacles)
    pair_tangents(np.array([[0.2, 0.2, 0.1], [0.8, 0.8, 0.1]]), np.full((2, 1), -1),
                  grid.obstacles, (0.0, 1.0, 0.0, 1.0), 1e-9)
    covered_discs(np.array([[0.5, 0.5, 0.2], [0.5, 0.5, 0.1]]), (0.0, 1.0, 0.0, 1.0), 1e-9)
