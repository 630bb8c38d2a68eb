"""The pose maps keep their promises: room to turn, the radius rule, headings, reasons."""

import numpy as np
import pytest

from planner.maps import Map
from tests.generated_poses import (
    BASES,
    HEADING_MODES,
    POSE_CLASSES,
    RIM_EPS,
    UNREACHABLE_KINDS,
    as_json,
    generate_pose,
    headings_only,
    without_pose,
)
from tests.shape_yardstick import clearance, scene

CASES = 6  # per class; each takes well under a second to draw
UNREACHABLE_CASES = 3 * len(UNREACHABLE_KINDS)


def free(s, point) -> float:
    """The robot centre's distance to the inflated obstacles and to the bounds (shapely and
    closed forms: tests/shape_yardstick.py, not the planner's kernels)."""
    p = np.asarray(point, float) - s.offset
    x0, x1, y0, y1 = s.box
    return min(clearance(s, p), p[0] - x0, x1 - p[0], p[1] - y0, y1 - p[1])


def ray(s, point, direction, eps: float) -> float:
    """How far ``point`` moves along ``direction`` before it reaches an inflated rim (or the
    bounds) shrunk by ``eps``, as the generator measures, so that from a point on a rim the
    chord beside it counts: sphere tracing on ``free``, each step within the free disc."""
    p, d = np.asarray(point, float), np.asarray(direction, float)
    t = 0.0
    for _ in range(10_000):
        step = free(s, p + t * d) + eps
        if step < 1e-3 * eps:
            return t
        t += step
    raise AssertionError("sphere tracing did not converge")


def angle_between(a: float, b: float) -> float:
    return abs(float(np.angle(np.exp(1j * (a - b)))))


def test_classes():
    assert {"clutter", "aisles", "office", "grid-maze", "open", "big-discs"} <= set(BASES)
    assert POSE_CLASSES[-1] == "unreachable"


@pytest.mark.parametrize("name", POSE_CLASSES)
def test_cases_are_seeded(name):
    assert as_json(generate_pose(name, 0)) == as_json(generate_pose(name, 0))
    assert as_json(generate_pose(name, 0)) != as_json(generate_pose(name, 1))


@pytest.mark.parametrize("name", list(BASES))
def test_reachable_cases_keep_the_promises(name):
    modes = set()
    for index in range(CASES):
        case = generate_pose(name, index)
        m = case.map
        Map.from_dict(m).validate()
        radius = m["min_turning_radius"]
        assert case.reachable and radius == case.radius > 0
        s = scene(m)
        tol = 1e-9 * s.scale
        # Room to turn: a free disc of radius 2R round each end.
        for end in ("start", "goal"):
            assert free(s, m[end]) >= 2 * radius - tol, (name, index, end)
        # The radius rule, and the narrowest chord measured again, independently, where the
        # generator found it.
        assert radius <= case.narrowest / 3 * (1 + 1e-12), (name, index)
        point, direction = (np.asarray(v) for v in case.pinch)
        eps = RIM_EPS * s.scale
        chord = ray(s, point, direction, eps) + ray(s, point, -direction, eps)
        assert chord == pytest.approx(case.narrowest, rel=1e-4, abs=1e-6 * s.scale), \
            (name, index)
        # Headings as the mode says: aligned ones along the route's first and last legs.
        assert case.headings in HEADING_MODES
        modes.add(case.headings)
        legs = np.diff(case.route, axis=0)
        legs = legs[np.hypot(*legs.T) > 0]
        first, last = (float(np.arctan2(v[1], v[0])) for v in (legs[0], legs[-1]))
        given = [m["start_heading"], m["goal_heading"]]
        assert (given[0] is None) == (case.headings == "goal-only")
        assert (given[1] is None) == (case.headings == "start-only")
        if case.headings == "aligned":
            assert angle_between(given[0], first) < 1e-12
            assert angle_between(given[1], last) < 1e-12
        if case.headings == "mixed":
            assert angle_between(given[0], first) < 1e-12 or angle_between(given[1],
                                                                            last) < 1e-12
        for h in given:
            assert h is None or np.isfinite(h)
        # The variants for the timing comparison.
        assert "start_heading" not in without_pose(m)
        assert "min_turning_radius" not in without_pose(m)
        assert headings_only(m)["min_turning_radius"] == 0.0
        assert headings_only(m)["start_heading"] == m["start_heading"]
    assert len(modes) >= 2, name


def test_unreachable_cases_hold_their_reason():
    kinds = set()
    for index in range(UNREACHABLE_CASES):
        case = generate_pose("unreachable", index)
        m = case.map
        Map.from_dict(m).validate()
        radius = m["min_turning_radius"]
        assert not case.reachable and case.headings in UNREACHABLE_KINDS
        assert case.reason.startswith(case.headings)
        kinds.add(case.headings)
        s = scene(m)
        eps = RIM_EPS * s.scale
        if case.headings == "u-turn":
            h = m["start_heading"]
            ahead = np.array([np.cos(h), np.sin(h)])
            across = np.array([-ahead[1], ahead[0]])
            # Closer than R to the corridor's sides either way: no half turn fits.
            for side in (across, -across):
                assert ray(s, m["start"], side, eps) < radius, index
            assert ray(s, m["start"], ahead, eps) < s.scale, index  # a closed end ahead
        else:
            at_goal = case.headings == "wall-behind-goal"
            end = np.asarray(m["goal" if at_goal else "start"], float)
            h = m["goal_heading"] + np.pi if at_goal else m["start_heading"]
            ahead = np.array([np.cos(h), np.sin(h)])
            across = np.array([-ahead[1], ahead[0]])
            # The wall is nearer than R ahead, and it runs on past any turn of radius R.
            for shift in np.linspace(-2 * radius, 2 * radius, 9):
                p = end + shift * across
                if free(s, p) > 0:
                    assert ray(s, p, ahead, eps) < radius, (index, shift)
    assert kinds == set(UNREACHABLE_KINDS)


def _witnessed(name: str, index: int):
    """Case ``index`` of a class built round a witness, checked valid and driven by it from
    start to goal; with its scene and the rim tolerance in its units."""
    from tests.bench.bench_poses import judge

    case = generate_pose(name, index)
    m = case.map
    Map.from_dict(m).validate()
    assert judge(m, case.witness).drivable, (name, index)
    assert np.allclose(case.witness[[0, -1]], [m["start"], m["goal"]])
    s = scene(m)
    return case, s, RIM_EPS * s.scale


def _across(s, point, eps: float) -> float:
    """The free width for the robot's centre across an aisle (along y) at ``point``."""
    return ray(s, point, (0.0, 1.0), eps) + ray(s, point, (0.0, -1.0), eps)


def test_turn_at_end_cases_hold_their_witness_and_no_aisle_turns_round():
    for index in range(CASES):
        case, s, eps = _witnessed("turn-at-end", index)
        for end in ("start", "goal"):  # across its aisle, under 2R of room for the centre
            assert _across(s, case.map[end], eps) < 2 * case.radius, (index, end)


def test_adjacent_aisles_cases_hold_their_witness_and_aisles_of_both_kinds():
    narrow = []
    for index in range(CASES):
        case, s, eps = _witnessed("adjacent-aisles", index)
        m = case.map
        narrow.append(_across(s, m["start"], eps) < 2 * case.radius)
        # The goal's aisle is the next one: one row of racks between them.
        lo, hi = sorted((m["start"][1], m["goal"][1]))
        between = [o for o in m["obstacles"]
                   if lo < min(y for _, y in o["points"]) < max(y for _, y in o["points"]) < hi]
        assert len(between) == 1, index
    assert any(narrow) and not all(narrow)


def test_same_aisle_cases_hold_their_witness_and_no_room_to_turn_in_the_aisle():
    for index in range(CASES):
        case, s, eps = _witnessed("same-aisle", index)
        m = case.map
        (xs, ys), (xg, yg) = m["start"], m["goal"]
        assert ys == yg and (xg < xs) == (index % 2 == 0), index  # behind, then ahead
        assert (m["start_heading"], m["goal_heading"]) == (0.0, np.pi)
        for end in ("start", "goal"):
            assert _across(s, m[end], eps) < 2 * case.radius, (index, end)


def test_stray_cells_cases_hold_their_witness_and_strays_in_the_yard():
    import base64

    for index in range(CASES):
        case, s, eps = _witnessed("stray-cells", index)
        m = case.map
        (xs, ys), (xg, yg) = m["start"], m["goal"]
        assert ys == yg and (xg < xs) == (index % 2 == 0), index
        for end in ("start", "goal"):
            assert _across(s, m[end], eps) < 2 * case.radius, (index, end)
        g = m["grid"]
        cells = np.frombuffer(base64.b64decode(g["data"]), np.int8).reshape(g["height"], -1)
        # East of the witness's loop only strays are occupied: some, but few.
        yard = cells[:, int(case.witness[:, 0].max() / g["resolution"]) - 1:]
        assert 0 < (yard == 100).sum() < 0.01 * yard.size, index


def test_the_benchmarks_judge_curvature_and_headings():
    """tests/bench/bench_poses.py's judge: a quarter circle of radius R sampled densely is
    drivable with R and its end tangents; a tighter bound or a turned heading is not."""
    from tests.bench.bench_poses import judge

    R = 5.0
    a = np.linspace(0, np.pi / 2, 400)
    path = np.column_stack([50 + R * np.sin(a), 40 + R * (1 - np.cos(a))])
    m = {"bounds": {"x_min": 0, "x_max": 100, "y_min": 0, "y_max": 100}, "obstacles": [],
         "robot_radius": 0.5, "start": path[0].tolist(), "goal": path[-1].tolist(),
         "start_heading": 0.0, "goal_heading": np.pi / 2, "min_turning_radius": R}
    # The chords' directions lag the tangents by half a step (2e-3 rad): headings in the
    # middle of the first and last chords.
    half = a[1] / 2
    m_chords = {**m, "start_heading": half, "goal_heading": np.pi / 2 - half}
    assert judge(m_chords, path).drivable
    assert not judge(m, path).headings_ok
    assert not judge({**m_chords, "min_turning_radius": R * 1.01}, path).curvature_ok
    assert not judge({**m_chords, "obstacles": [{"x": 52.0, "y": 41.0, "r": 0.5}]},
                     path).clear


def test_the_ompl_checker_is_exact():
    """tests/bench/bench_peer_ompl.py's validity checker agrees with the exact distance at
    random points, raster cells or not."""
    from planner.scene import build_scene
    from tests.bench.bench_peer_ompl import Checker
    from tests.generated_poses import room

    rng = np.random.default_rng(0)
    for name in ("aisles", "office", "big-discs"):
        world = Map.from_dict(generate_pose(name, 0).map)
        capsules = build_scene(world).capsules
        check = Checker(capsules, world.bounds, 1e-3)
        x0, x1, y0, y1 = world.bounds
        points = np.column_stack([rng.uniform(x0 - 1, x1 + 1, 5000),
                                  rng.uniform(y0 - 1, y1 + 1, 5000)])
        grown = capsules.copy()
        grown[:, 4] += 1e-3
        exact = room(grown, world.bounds, points) >= 0
        assert [check(x, y) for x, y in points] == exact.tolist(), name
