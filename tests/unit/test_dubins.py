"""Dubins paths against OMPL, their own end poses, sampled curvature and the relaxed problem."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from planner.dubins import (
    WORDS,
    DubinsPath,
    Piece,
    dubins_from_point,
    dubins_paths,
    dubins_shortest,
    dubins_to_point,
    piece_table,
)
from planner.geometry import menger_curvature, polyline_lengths

TAU = 2.0 * math.pi
SWEEP = np.linspace(-math.pi, math.pi, 3600, endpoint=False)


def random_pair(rng: np.random.Generator) -> tuple[tuple, tuple, float]:
    """Two poses and a radius over six decades of scale, headings well outside [-pi, pi]."""
    scale = 10.0 ** rng.uniform(-3, 3)
    radius = scale * rng.uniform(0.1, 3.0)
    q0 = (*(scale * rng.uniform(-10, 10, 2)), rng.uniform(-10, 10))
    q1 = (*(scale * rng.uniform(-10, 10, 2)), rng.uniform(-10, 10))
    return q0, q1, radius


def pose_error(a, b) -> float:
    """Largest of the position error relative to the poses' size and the heading error."""
    size = max(1.0, *map(abs, (a[0], a[1], b[0], b[1])))
    turn = math.remainder(math.remainder(a[2], TAU) - math.remainder(b[2], TAU), TAU)
    return max(math.hypot(a[0] - b[0], a[1] - b[1]) / size, abs(turn))


def test_lengths_match_ompl_on_random_pose_pairs():
    ob = pytest.importorskip("ompl.base",
                             reason="OMPL, the independent Dubins oracle: pip install ompl")
    rng = np.random.default_rng(21)
    for _ in range(400):
        q0, q1, radius = random_pair(rng)
        space = ob.DubinsStateSpace(radius)
        a, b = space.allocState(), space.allocState()
        for state, q in ((a, q0), (b, q1)):
            state.setXY(q[0], q[1])
            state.setYaw(math.remainder(q[2], TAU))
        assert dubins_shortest(q0, q1, radius).length == pytest.approx(
            space.distance(a, b), rel=1e-9), (q0, q1, radius)


def test_every_feasible_word_ends_at_the_goal_pose():
    rng = np.random.default_rng(5)
    for _ in range(300):
        q0, q1, radius = random_pair(rng)
        paths = dubins_paths(q0, q1, radius)
        words = [p.word for p in paths]
        assert {"LSL", "RSR"} <= set(words) and len(set(words)) == len(words)
        assert set(words) <= set(WORDS)
        assert [p.length for p in paths] == sorted(p.length for p in paths)
        for path in paths:
            assert min(path.lengths) >= 0.0
            assert pose_error(path.end(), q1) < 1e-9, (path, q1)
            assert sum(p.length for p in path.pieces) == pytest.approx(path.length, rel=1e-15)


def test_known_lengths():
    r = 2.0
    ahead = dubins_shortest((1.0, 1.0, 0.0), (11.0, 1.0, 0.0), r)
    assert ahead.length == pytest.approx(10.0) and [p.kind for p in ahead.pieces] == ["S"]
    half_turn = dubins_shortest((0.0, 0.0, 0.0), (0.0, 2 * r, math.pi), r)
    assert half_turn.length == pytest.approx(math.pi * r)
    assert [p.kind for p in half_turn.pieces] == ["L"]
    # Turning about on the spot: LRL of 60 + 300 ... degrees, 7/3 pi r (and OMPL agrees).
    assert dubins_shortest((0.0, 0.0, 0.0), (0.0, 0.0, math.pi), r).length == pytest.approx(
        7 / 3 * math.pi * r)
    # A goal just behind, same heading: a full loop and a little.
    assert dubins_shortest((0.0, 0.0, 0.0), (-1e-9, 0.0, 0.0), r).length == pytest.approx(
        TAU * r, rel=1e-6)


@pytest.mark.parametrize("heading", [0.0, 1.0, -3.0, 20.0, 1e6])
def test_same_pose_is_a_path_of_length_zero(heading: float):
    # heading + 2 pi rounds to another pose at 1e6 (an ulp there is 1e-10 rad): a loop.
    turns = [0.0, TAU, -3 * TAU] if abs(heading) < 100 else [0.0]
    for q1 in [(3.0, -4.0, heading + turn) for turn in turns]:
        path = dubins_shortest((3.0, -4.0, heading), q1, 0.7)
        assert path.length == 0.0 and path.lengths == (0.0, 0.0, 0.0) and path.pieces == ()
        assert pose_error(path.end(), q1) < 1e-12
        assert path.sample(0.1).tolist() == [[3.0, -4.0]]


def test_tangent_circles_and_collinear_poses_keep_the_short_path():
    r = 1.5
    # Two arcs meeting where their circles touch (the straight of LSR has length 0).
    joint = Piece("L", (0.0, 0.0, 0.3), 1.2 * r, r).end()
    goal = Piece("R", joint, 0.8 * r, r).end()
    path = dubins_shortest((0.0, 0.0, 0.3), goal, r)
    assert path.length == pytest.approx(2.0 * r, rel=1e-9) and pose_error(path.end(), goal) < 1e-9
    # Collinear: straight ahead, and heading back along the line both ways.
    for q1 in [(5.0, 0.0, 0.0), (5.0, 0.0, math.pi), (-5.0, 0.0, math.pi), (-5.0, 0.0, 0.0)]:
        for path in dubins_paths((0.0, 0.0, 0.0), q1, r):
            assert pose_error(path.end(), q1) < 1e-9


def test_pieces_geometry():
    r = 2.5
    for kind, sign in (("L", 1.0), ("R", -1.0)):
        piece = Piece(kind, (1.0, 2.0, 0.4), 3.0, r)
        assert np.linalg.norm(piece.centre - [1.0, 2.0]) == pytest.approx(r)
        assert np.linalg.norm(piece.centre - piece.end()[:2]) == pytest.approx(r)
        assert piece.sweep == pytest.approx(sign * 3.0 / r)
        assert piece.end()[2] == pytest.approx(0.4 + sign * 3.0 / r)
    straight = Piece("S", (1.0, 2.0, 0.4), 3.0, r)
    assert straight.centre is None and straight.sweep == 0.0
    assert straight.end() == pytest.approx((1.0 + 3 * math.cos(0.4), 2.0 + 3 * math.sin(0.4), 0.4))


def check_samples(path: DubinsPath, q1, max_step: float) -> None:
    pts = path.sample(max_step)
    r = path.radius
    assert pose_error((*pts[0], 0.0), (*path.start[:2], 0.0)) == 0.0
    assert pose_error((*pts[-1], 0.0), (*q1[:2], 0.0)) < 1e-9
    for piece in path.pieces:  # every junction is a sample, exactly
        assert (pts == piece.end()[:2]).all(axis=1).any()
    size = max(1.0, float(np.abs(pts).max()))
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert steps.min() >= 1e-12 * size and steps.max() <= max_step * (1 + 1e-9)
    if len(pts) > 2:
        assert menger_curvature(pts).max() <= (1.0 / r) * (1 + 1e-9)
    # A chord of an arc step s is shorter than the arc by at most s^3 / (24 r^2).
    polyline = float(polyline_lengths(pts))
    assert polyline <= path.length * (1 + 1e-12)
    assert polyline >= path.length * (1 - (max_step / r) ** 2 / 24) - 1e-9 * size
    # Headings at the ends: the first and last chords are off by half an arc step at most.
    for (a, b), heading in (((pts[0], pts[1]), path.start[2]), ((pts[-2], pts[-1]), q1[2])):
        chord = math.atan2(b[1] - a[1], b[0] - a[0])
        assert abs(math.remainder(chord - heading, TAU)) <= max_step / (2 * r) + 1e-9


def test_samples_lie_on_the_path():
    rng = np.random.default_rng(8)
    for _ in range(200):
        scale = 10.0 ** rng.uniform(-2, 2)
        r = scale * rng.uniform(0.2, 3.0)
        q0 = (*(scale * rng.uniform(-5, 5, 2)), rng.uniform(-7, 7))
        q1 = (*(scale * rng.uniform(-5, 5, 2)), rng.uniform(-7, 7))
        for path in dubins_paths(q0, q1, r):
            check_samples(path, q1, r * rng.uniform(0.01, 0.5))


def test_arc_samples_have_exactly_the_turning_curvature():
    r = 3.0
    q0 = (10.0, -20.0, 0.2)
    path = dubins_shortest(q0, Piece("L", q0, 2.0 * r, r).end(), r)
    assert [p.kind for p in path.pieces] == ["L"] and path.length == pytest.approx(2.0 * r)
    pts = path.sample(0.05)
    assert menger_curvature(pts) == pytest.approx(1.0 / r, rel=1e-9)


def test_near_degenerate_pieces_sample_without_curvature_spikes():
    """A middle piece of 1e-16 .. 1e-4 radii: its junctions' rounding must not read as a
    sharp turn (the planner checks the bound to 1e-3); the ends stay exact."""
    rng = np.random.default_rng(34)
    for _ in range(300):
        r = 10.0 ** rng.uniform(-2, 2)
        q0 = (*(r * rng.uniform(-5, 5, 2)), rng.uniform(-7, 7))
        pose = q0
        for kind, length in zip(rng.choice(list("LRS"), 3),
                                r * np.array([rng.uniform(0.1, 3), 10 ** rng.uniform(-16, -4),
                                              rng.uniform(0.1, 3)]), strict=True):
            pose = Piece(str(kind), pose, float(length), r).end()
        for path in dubins_paths(q0, pose, r):
            pts = path.sample(r * rng.uniform(0.01, 0.3))
            size = max(1.0, float(np.abs(pts).max()))
            assert (pts[0] == path.start[:2]).all() and (pts[-1] == path.end()[:2]).all()
            assert pose_error((*pts[-1], 0.0), (*pose[:2], 0.0)) < 1e-9
            assert np.linalg.norm(np.diff(pts, axis=0), axis=1).min() >= 1e-12 * size
            assert menger_curvature(pts).max() <= (1.0 / r) * (1 + 1e-5)


def relaxed_cases(rng: np.random.Generator, n: int):
    """Poses and points, every other point inside one of the pose's turning circles."""
    for i in range(n):
        r = rng.uniform(0.5, 3.0)
        q = (*rng.uniform(-4, 4, 2), rng.uniform(-7, 7))
        if i % 2:
            point = rng.uniform(-8, 8, 2)
        else:  # inside a turning circle: the CC case
            side = rng.choice([-1.0, 1.0])
            centre = np.array(q[:2]) + side * r * np.array([-math.sin(q[2]), math.cos(q[2])])
            angle = rng.uniform(0, TAU)
            point = centre + r * math.sqrt(rng.uniform()) * np.array([math.cos(angle),
                                                                     math.sin(angle)])
        yield q, point, r


def test_to_point_is_the_minimum_over_final_headings():
    for q0, point, r in relaxed_cases(np.random.default_rng(13), 24):
        relaxed = dubins_to_point(q0, point, r)
        swept = np.array([dubins_shortest(q0, (*point, h), r).length for h in SWEEP])
        assert relaxed <= swept.min() + 1e-12 * r
        # A tenth of a degree's sweep comes within a quadratic 1e-6 r of the optimum.
        assert relaxed >= swept.min() - 1e-5 * r


def test_from_point_is_the_minimum_over_initial_headings():
    for q1, point, r in relaxed_cases(np.random.default_rng(17), 24):
        relaxed = dubins_from_point(point, q1, r)
        swept = np.array([dubins_shortest((*point, h), q1, r).length for h in SWEEP])
        assert relaxed <= swept.min() + 1e-12 * r
        assert relaxed >= swept.min() - 1e-5 * r


finite = st.floats(-1e3, 1e3, allow_nan=False)
heading = st.floats(-1e4, 1e4, allow_nan=False)
poses = st.tuples(finite, finite, heading)
radii = st.floats(1e-2, 1e2)


@settings(max_examples=300, deadline=None)
@given(poses, poses, radii)
@example((0.0, 0.0, 19.0), (0.0, 4.7799e-10, 19.0), 19.0)
@example((1e-10, 0.0, 250.0), (0.0, 0.0, 0.0), 49.0)
def test_shortest_reaches_the_goal_and_bounds_hold(q0, q1, r):
    path = dubins_shortest(q0, q1, r)
    assert pose_error(path.end(), q1) < 1e-9
    gap = math.hypot(q1[0] - q0[0], q1[1] - q0[1])
    # Angles snap within 1e-12 of 0, and circles that overlap by up to 2.5e-11 R count as
    # touching (LSR/RSL's straight within 1e-10 R^2 of zero squared).
    assert path.length >= gap * (1 - 1e-12) - 3e-11 * r
    # Never worse than any other word; the relaxed problems are lower bounds.
    assert all(path.length <= p.length for p in dubins_paths(q0, q1, r))
    slack = 1e-9 * max(r, path.length)
    # A goal within the end tolerance of the start is reached by a path of almost nothing,
    # but a point that near, off to one side, takes a whole loop in exact arithmetic
    # (4.8e-10 apart, r = 19: 119.4); the relaxed bounds hold beyond the tolerance.
    if gap > 1e-9 * max(1.0, *map(abs, (q0[0], q0[1], q1[0], q1[1]))):
        assert dubins_to_point(q0, q1[:2], r) <= path.length + slack
        assert dubins_from_point(q0[:2], q1, r) <= path.length + slack
    # The relaxed length snaps as the path's does: a point 2e-12 R behind the start
    # (1e-10 at R = 49) is reached by a path of nothing.
    assert dubins_to_point(q0, q1[:2], r) >= gap * (1 - 1e-12) - 3e-11 * r


@settings(max_examples=200, deadline=None)
@given(poses, poses, radii, st.floats(1e-4, 1e4), st.floats(-10, 10), finite, finite)
def test_lengths_scale_and_move_with_the_plane(q0, q1, r, k, turn, tx, ty):
    """Length(k * poses, k * r) = k * length, and a rigid motion changes nothing."""
    base = dubins_shortest(q0, q1, r).length
    scaled = dubins_shortest((k * q0[0], k * q0[1], q0[2]), (k * q1[0], k * q1[1], q1[2]), k * r)
    assert scaled.length == pytest.approx(k * base, rel=1e-9, abs=1e-9 * k * r)
    c, s = math.cos(turn), math.sin(turn)

    def move(q):
        return c * q[0] - s * q[1] + tx, s * q[0] + c * q[1] + ty, q[2] + turn

    moved = dubins_shortest(move(q0), move(q1), r).length
    size = max(r, *map(abs, (*q0[:2], *q1[:2], tx, ty)))
    assert moved == pytest.approx(base, rel=1e-9, abs=1e-9 * size)


def test_a_short_straight_ahead_is_the_straight_not_a_near_tangent_lsr():
    """Between poses a few thousandths of R apart on one line, the near-touching circles of
    LSR and RSL must not round to a shorter length than the straight (LSL's exact d)."""
    path = dubins_shortest((0.0, 0.0, 0.0), (0.0078125, 0.0, 0.0), 50.0)
    assert path.length == 0.0078125
    assert path.word in ("LSL", "RSR")


@pytest.mark.parametrize("seed", range(3))
def test_the_piece_table_is_the_paths_straights_and_arcs(seed):
    """Every densely sampled point of every path lies on one of its own table rows, and
    every row's ends lie on its path: the table is the paths, piece for piece."""
    rng = np.random.default_rng(seed)
    paths = [p for _ in range(40) for p in dubins_paths(*random_pair(rng))]
    table = piece_table(paths)
    a, b, on_line = table.segments()
    arcs, on_arc = table.arcs()
    for i, path in enumerate(paths):
        scale = max(1.0, path.radius, *map(abs, path.start[:2]), path.length)
        dense = path.sample(path.radius * 0.01)
        gaps = [np.full(len(dense), np.inf)]
        for pa, pb in zip(a[on_line == i], b[on_line == i], strict=True):
            t = np.clip((dense - pa) @ (pb - pa) / max((pb - pa) @ (pb - pa), 1e-300), 0, 1)
            gaps.append(np.linalg.norm(dense - (pa + t[:, None] * (pb - pa)), axis=1))
        for cx, cy, r, t0, sweep in arcs[on_arc == i]:
            angle = np.arctan2(dense[:, 1] - cy, dense[:, 0] - cx)
            on = (angle - t0 + 1e-9) % TAU <= sweep + 2e-9
            gaps.append(np.where(on, np.abs(np.hypot(dense[:, 0] - cx, dense[:, 1] - cy) - r),
                                 np.inf))
        assert np.min(gaps, axis=0).max() <= 1e-9 * scale
        ends = [path.start[:2], path.end()[:2]]
        for cx, cy, r, t0, sweep in arcs[on_arc == i]:
            ends += [(cx + r * math.cos(t), cy + r * math.sin(t)) for t in (t0, t0 + sweep)]
        ends += [*a[on_line == i], *b[on_line == i]]
        assert max(np.min(np.linalg.norm(dense - np.asarray(e), axis=1)) for e in ends) \
            <= 1e-9 * scale + path.radius * 0.01
