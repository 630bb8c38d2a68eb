"""Poses and a turning radius: drivable paths from pose to pose, honest verdicts where none is."""

import math

import numpy as np
import pytest

from planner.geometry import menger_curvature
from planner.maps import MapError
from planner.plan import plan

CLUTTER = {"bounds": {"x_min": 0, "x_max": 20, "y_min": 0, "y_max": 20},
           "start": [2, 2], "goal": [18, 18], "robot_radius": 0.3,
           "obstacles": [{"x": 10, "y": 10, "r": 2}, {"x": 6, "y": 13, "r": 1.5},
                         {"x": 14, "y": 6, "r": 1.5}]}


def heading_error(d: np.ndarray, heading: float) -> float:
    a = np.arctan2(d[1], d[0]) - heading
    return abs((a + np.pi) % (2 * np.pi) - np.pi)


def assert_drivable(result: dict, m: dict) -> None:
    path = np.array(result.path)
    assert result.feasible, result.violations
    assert result.violations == ()
    radius = m.get("min_turning_radius") or 0.0
    if radius:
        assert result.metrics.curvature_bound == pytest.approx(1 / radius)
        assert menger_curvature(path).max() <= (1 + 1e-3) / radius
        assert result.metrics.max_curvature <= (1 + 1e-3) / radius
    if m.get("start_heading") is not None:
        assert heading_error(path[1] - path[0], m["start_heading"]) <= 1e-3
    if m.get("goal_heading") is not None:
        assert heading_error(path[-1] - path[-2], m["goal_heading"]) <= 1e-3


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("poses", [(0.0, 1.57), (np.pi / 2, 0.3), (None, 0.5), (2.0, None),
                                   (None, None)])
def test_clutter_is_planned_drivable_and_near_the_lower_bound(seed, poses):
    m = {**CLUTTER, "start_heading": poses[0], "goal_heading": poses[1],
         "min_turning_radius": 2.0}
    result = plan(m, {"seed": seed})
    assert_drivable(result, m)
    opt = result.optimality
    assert opt.lower_bound >= opt.shortest_length - 1e-9
    if poses[0] is not None or poses[1] is not None:
        assert opt.dubins_length is not None
    assert opt.length_ratio <= 1.05


def test_an_open_field_gets_the_exact_dubins_optimum():
    m = {"bounds": {"x_min": 0, "x_max": 50, "y_min": 0, "y_max": 50}, "start": [10, 10],
         "goal": [30, 12], "start_heading": np.pi / 2, "goal_heading": -np.pi / 2,
         "min_turning_radius": 4.0}
    result = plan(m, {"seed": 0})
    assert_drivable(result, m)
    assert result.optimality.status == "exact"
    assert result.optimality.lower_bound == result.optimality.dubins_length
    assert result.optimality.length_ratio <= 1.001


def test_same_request_same_seed_same_path():
    m = {**CLUTTER, "start_heading": 0.3, "goal_heading": 1.2, "min_turning_radius": 1.5}
    assert np.array_equal(plan(m, {"seed": 7}).path, plan(m, {"seed": 7}).path)


def test_headings_without_a_radius_leave_and_arrive_along_them():
    m = {**CLUTTER, "start_heading": -2.5, "goal_heading": 2.0}
    result = plan(m, {"seed": 1})
    assert_drivable(result, m)
    assert result.optimality.status == "exact"
    assert result.optimality.length_ratio <= 1.01


@pytest.mark.parametrize("turns", [1e6, 1e14, -1e20, 1e99])
@pytest.mark.parametrize("radius", [0.0, 1.5])
def test_a_heading_is_read_modulo_two_pi_however_large(turns, radius):
    """A heading of 1e14 rad and more was planned as no heading: the difference the
    verdict takes modulo 2 pi lost its direction, so every stub along it was refused."""
    m = {**CLUTTER, "start_heading": turns, "min_turning_radius": radius}
    result = plan(m, {"seed": 1})
    assert result.feasible, result.violations
    first = np.subtract(*np.array(result.path)[[1, 0]])
    # Against the heading's own direction (cosine and sine reduce any angle exactly).
    along = np.array([np.cos(turns), np.sin(turns)])
    cross = along[0] * first[1] - along[1] * first[0]
    assert abs(np.arctan2(cross, along @ first)) <= 1e-3
    reduced = math.atan2(math.sin(turns), math.cos(turns))  # as the map reads it
    same = plan({**m, "start_heading": reduced}, {"seed": 1})
    assert np.array_equal(result.path, same.path)


def corridor(width: float) -> dict:
    """A dead-end corridor along x, walls above and below, closed by the bounds."""
    return {"bounds": {"x_min": 0, "x_max": 30, "y_min": 0, "y_max": 10}, "robot_radius": 0.2,
            "obstacles": [
                {"type": "polygon", "points": [[0, 0], [30, 0], [30, 5 - width / 2],
                                               [0, 5 - width / 2]]},
                {"type": "polygon", "points": [[0, 5 + width / 2], [30, 5 + width / 2],
                                               [30, 10], [0, 10]]}]}


def test_a_u_turn_in_a_corridor_narrower_than_two_radii_is_infeasible():
    m = {**corridor(2.0), "start": [15, 5], "goal": [8, 5], "start_heading": 0.0,
         "goal_heading": np.pi, "min_turning_radius": 1.5}
    result = plan(m, {"seed": 0})
    assert not result.feasible
    assert result.violations
    assert result.optimality.detail


@pytest.mark.parametrize("room", [1e-3, 1e-5])
def test_a_heading_at_a_wall_with_little_room_for_its_turn_is_driven(room):
    """Facing a wall, the first turn keeps ``room`` from it: the seed's stub along the
    heading (1e-3 R) took that room, so no Dubins curve kept clear, although the exact
    one does."""
    m = {"bounds": {"x_min": -10, "x_max": 20, "y_min": -5, "y_max": 15},
         "start": [2.0 + room, 5], "goal": [18, 5], "robot_radius": 0.5,
         "obstacles": [{"x": 10, "y": 5, "r": 1},
                       {"type": "polygon", "points": [[-5, -5], [-0.5, -5], [-0.5, 15],
                                                      [-5, 15]]}],
         "start_heading": np.pi, "goal_heading": 0.0, "min_turning_radius": 2.0}
    result = plan(m, {"seed": 1})
    assert_drivable(result, m)
    assert result.optimality.status == "exact"
    assert result.length <= result.optimality.dubins_length * 1.001


def test_the_same_corridor_driven_straight_is_feasible():
    m = {**corridor(2.0), "start": [2, 5], "goal": [28, 5], "start_heading": 0.0,
         "goal_heading": 0.0, "min_turning_radius": 1.5}
    result = plan(m, {"seed": 0})
    assert_drivable(result, m)


def test_a_heading_into_a_wall_closer_than_the_radius_is_infeasible():
    m = {"bounds": {"x_min": 0, "x_max": 40, "y_min": 0, "y_max": 40}, "start": [2, 20],
         "goal": [30, 20], "start_heading": np.pi, "goal_heading": 0.0,
         "min_turning_radius": 3.0}
    result = plan(m, {"seed": 0})
    assert not result.feasible
    assert {v.constraint for v in result.violations} & {
        "bounds", "collision", "curvature", "start_heading"}


@pytest.mark.parametrize("search", ["1d", "2d"])
def test_the_papers_searches_carry_the_constraints_as_penalties(search):
    m = {**CLUTTER, "start_heading": 0.8, "goal_heading": 0.8, "min_turning_radius": 1.0}
    result = plan(m, {"seed": 0, "search": search, "population": 20, "iterations": 30})
    assert result.search == search
    # Whatever it finds, the verdict is the result's own, with its reasons.
    assert result.feasible == (result.violations == ())


@pytest.mark.parametrize("count", [12, 120])
@pytest.mark.parametrize("seed", range(3))
def test_the_seeds_clearance_test_is_exact_on_straights_and_arcs(seed, count):
    """turning's test of Dubins joins against discs and the bounds agrees with a dense
    sampling of each path: clear where every sample keeps out, blocked where one enters
    by more than the sampling's own error; with few discs (all tested) and many (a grid
    index)."""
    from planner.dubins import dubins_paths
    from planner.spatial import GridIndex
    from planner.turning import Clearance

    rng = np.random.default_rng(seed)
    bounds = (0.0, 20.0, 0.0, 10.0)
    discs = np.column_stack([rng.uniform(0, 20, count), rng.uniform(0, 10, count),
                             rng.uniform(0.2, 1.0, count) * np.sqrt(12 / count)])
    paths = []
    for _ in range(60):
        q0 = (*rng.uniform((1, 1), (19, 9)), rng.uniform(-np.pi, np.pi))
        q1 = (*rng.uniform((1, 1), (19, 9)), rng.uniform(-np.pi, np.pi))
        paths += dubins_paths(q0, q1, rng.uniform(0.5, 2.0))
    clearance = Clearance.build(discs, bounds, 1.0)
    assert isinstance(clearance.index, GridIndex) == (count > 12)
    exact = clearance.of(paths)
    step = 1e-3
    sagitta = step * step / (8 * 0.5)
    for path, ok in zip(paths, exact, strict=True):
        p = path.sample(step)
        depth = (discs[:, 2] - np.hypot(p[:, None, 0] - discs[:, 0],
                                        p[:, None, 1] - discs[:, 1])).max()
        out = max(bounds[0] - p[:, 0].min(), p[:, 0].max() - bounds[1],
                  bounds[2] - p[:, 1].min(), p[:, 1].max() - bounds[3])
        worst = max(depth, out)
        if ok:
            assert worst <= 1e-9
        else:
            assert worst >= -(step + sagitta)
    assert 0 < exact.sum() < len(exact)


def slot_wall(width: float, thickness: float, at: float = 10.0) -> dict:
    """A wall across a 20 x 20 map with one slot through it, ``width`` wide between the
    polygons (a robot of radius 0.3 keeps width - 0.6 of it), ``thickness`` deep."""
    x0, x1 = 10.0 - 0.5 * thickness, 10.0 + 0.5 * thickness
    lo, hi = at - 0.5 * width, at + 0.5 * width
    return {"bounds": {"x_min": 0, "x_max": 20, "y_min": 0, "y_max": 20}, "robot_radius": 0.3,
            "obstacles": [{"type": "polygon", "points": [[x0, 0], [x1, 0], [x1, lo], [x0, lo]]},
                          {"type": "polygon", "points": [[x0, hi], [x1, hi], [x1, 20], [x0, 20]]}]}


@pytest.mark.parametrize(("start", "goal", "headings", "radius"), [
    ([2, 13], [18, 7], (0.0, 0.0), 1.0),
    ([2, 13], [18, 7], (None, None), 1.0),
    ([2, 16], [17, 4], (-0.5, 0.3), 1.5),
    ([3, 4], [18, 15], (0.8, None), 1.2),
])
def test_a_slot_narrower_than_two_radii_is_driven_straight_through(start, goal, headings,
                                                                   radius):
    """Obstacles grown by R close the slot (0.4 of free width against R >= 1), yet a
    vehicle lines up, drives straight through and turns on the far side: planned drivable,
    clear by shapely, and near the lower bound."""
    from tests.shape_yardstick import collides

    m = {**slot_wall(1.0, 4.0), "start": start, "goal": goal, "start_heading": headings[0],
         "goal_heading": headings[1], "min_turning_radius": radius}
    result = plan(m, {"seed": 0})
    assert_drivable(result, m)
    assert not collides(m, np.array(result.path))
    assert result.length <= 1.05 * result.optimality.lower_bound


@pytest.mark.parametrize("seed", range(6))
def test_slots_of_drawn_widths_depths_and_poses_are_driven_through(seed):
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.6, 2.0)
    width = 0.6 + rng.uniform(0.1, 1.0) * radius  # free width 0.1 R to R: closed when grown
    m = {**slot_wall(width, rng.uniform(0.5, 6.0), rng.uniform(8, 12)),
         "start": [rng.uniform(1, 3), rng.uniform(4, 16)],
         "goal": [rng.uniform(17, 19), rng.uniform(4, 16)],
         "start_heading": rng.uniform(-0.5, 0.5), "goal_heading": rng.uniform(-0.5, 0.5),
         "min_turning_radius": radius}
    result = plan(m, {"seed": int(seed)})
    assert_drivable(result, m)


def test_a_slot_beside_a_wide_opening_is_not_passed_by_for_the_detour():
    """The grown obstacles close the slot but not the wide opening at the wall's end: the
    route among them goes round (1.33 of the lower bound), the plan goes through."""
    m = {**slot_wall(1.0, 4.0), "start": [2, 12], "goal": [18, 8], "start_heading": 0.0,
         "goal_heading": 0.0, "min_turning_radius": 1.0}
    m["obstacles"][1]["points"] = [[8, 10.5], [12, 10.5], [12, 16], [8, 16]]
    result = plan(m, {"seed": 0})
    assert_drivable(result, m)
    assert result.length <= 1.01 * result.optimality.lower_bound


@pytest.mark.parametrize("size", [1.0, 1000.0])
@pytest.mark.parametrize("relative", [1e-300, 1e-160, 1e-14, 1e-10, 3e-7])
@pytest.mark.parametrize("headings", [(0.0, 3.14), (0.0, None), (None, 1.0)])
def test_a_turning_radius_far_below_the_map_drives_as_a_turn_on_the_spot(size, relative,
                                                                         headings):
    """Below 1e-6 of the map the planner turns on a circle of that size: the yardstick once
    cut the straight pieces of the Dubins curve at a step of the radius (hundreds of
    millions of points, OUT_OF_MEMORY), arcs of 1e-10 of the map rounded to chords 22
    degrees off the heading, and the Dubins length overflowed below 1e-160."""
    m = {"bounds": {"x_min": 0, "x_max": size, "y_min": 0, "y_max": size},
         "start": [0.1 * size, 0.1 * size], "goal": [0.9 * size, 0.9 * size],
         "robot_radius": 0.02 * size, "min_turning_radius": relative * size,
         "start_heading": headings[0], "goal_heading": headings[1]}
    result = plan(m, {"seed": 1})
    assert_drivable(result, m)
    assert result.optimality.dubins_length is not None
    assert result.optimality.length_ratio == pytest.approx(1.0, abs=1e-5)
    assert "was planned as" in result.optimality.detail


def test_a_turning_radius_beyond_a_million_maps_is_refused_and_one_within_drives_straight():
    m = {"bounds": {"x_min": 0, "x_max": 10, "y_min": 0, "y_max": 10}, "start": [1, 5],
         "goal": [9, 5], "start_heading": 0.0, "goal_heading": 0.0, "robot_radius": 0.2}
    for radius in (1e7 * 1.000001, 1e14):
        with pytest.raises(MapError, match="more than 1e[+]06 times") as refused:
            plan({**m, "min_turning_radius": radius}, {"seed": 1})
        assert refused.value.location == ("min_turning_radius",)
    result = plan({**m, "min_turning_radius": 1e7}, {"seed": 1})
    assert result.feasible and result.length == pytest.approx(8.0)
    assert result.optimality.status == "exact" and result.optimality.dubins_length == 8.0


@pytest.mark.parametrize("radius", [1e3, 1.5e5, 1e6, 1e7])
def test_a_radius_thousands_of_maps_drives_straight_along_headings_a_rounding_off(radius):
    """Headings of 0.785398 on a diagonal (pi / 4 rounded) need a Dubins S-curve that bends
    by less than its arc points, computed from a centre 1e6 away, keep: past 1e4 maps the
    path failed its curvature, or (its first stub a share of R) left the bounds by 1,000."""
    m = {"bounds": {"x_min": 0, "x_max": 10, "y_min": 0, "y_max": 10}, "start": [1, 1],
         "goal": [9, 9], "start_heading": 0.785398, "goal_heading": 0.785398,
         "min_turning_radius": radius}
    result = plan(m, {"seed": 1})
    assert_drivable(result, m)
    assert result.length == pytest.approx(8 * math.sqrt(2), rel=1e-9)


def test_a_radius_past_the_map_keeps_its_seed_in_the_bounds_where_no_path_drives():
    m = {"bounds": {"x_min": 0, "x_max": 10, "y_min": 0, "y_max": 10}, "start": [1, 1],
         "goal": [9, 9], "start_heading": 0.785398, "goal_heading": 0.785398,
         "min_turning_radius": 1e6, "obstacles": [{"x": 5, "y": 5, "r": 1}]}
    result = plan(m, {"seed": 1})
    path = np.array(result.path)
    assert not result.feasible
    assert path.min() >= 0.0 and path.max() <= 10.0


def _racks() -> list[dict]:
    """A warehouse of 3 x 4 racks 10 x 2, aisles 3 wide, 2 between racks in a row."""
    return [{"type": "polygon", "points": [[x, y], [x + 10, y], [x + 10, y + 2], [x, y + 2]]}
            for y in (3.0, 8.0, 13.0, 18.0) for x in (2.0, 14.0, 26.0)]


@pytest.mark.parametrize("radius", [1.3, 1.4, 1.6])
@pytest.mark.parametrize(("start", "goal", "headings"), [
    ([8, 1.5], [20, 6.5], (0.0, np.pi)),  # east along one aisle, back west along the next
    ([1, 1.5], [37, 13], (np.pi / 2, -np.pi / 2)),  # north at the left wall, south at the end
])
def test_aisles_narrower_than_two_radii_are_left_round_the_racks_ends(radius, start, goal,
                                                                    headings):
    """Neither the exact route (through the 2 m gaps between racks) nor the one among
    racks grown by R (which closes every aisle) can be driven: the path that drives to
    the end of the row and turns there, 47-55 m, was missed from R = 1.4 on, and R = 1.3
    found a way 23 % longer. Routes among racks grown by part of R now lead the way."""
    m = {"bounds": {"x_min": 0, "x_max": 40.0, "y_min": 0, "y_max": 23.0}, "start": start,
         "goal": goal, "obstacles": _racks(), "robot_radius": 0.3,
         "start_heading": headings[0], "goal_heading": headings[1],
         "min_turning_radius": radius}
    result = plan(m, {"seed": 3})
    assert_drivable(result, m)
    assert result.length < (49.0 if start == [8, 1.5] else 56.0)


@pytest.mark.parametrize("index", range(8))
def test_a_u_turn_at_the_end_of_the_rows_is_driven_no_longer_than_the_witness(index):
    """tests/generated_poses.py's turn-at-end class: the start faces along an aisle too
    narrow to turn in, the goal back along another. Half of these were answered
    infeasible: every route the chains followed left the start backwards, the shortest
    way, which a vehicle facing the other way cannot take."""
    from tests.generated_poses import generate_pose

    case = generate_pose("turn-at-end", index)
    result = plan(case.map, {"seed": 0})
    assert_drivable(result, case.map)
    witness = float(np.linalg.norm(np.diff(case.witness, axis=0), axis=1).sum())
    assert result.length <= witness


@pytest.mark.parametrize("index", range(16))
def test_a_trip_to_the_next_aisle_is_driven_no_longer_than_the_witness(index):
    """tests/generated_poses.py's adjacent-aisles class (a QA pass's warehouse trips).
    Before, 2 of these 16 were answered infeasible: the join to the route among grown
    racks landed on a bend tighter than R (a rack's edge near an end grows by less) and
    kept the rest of it. 6 more were driven 1.2-2.0 times the witness: that route went
    round the far end of the row, and the joins turned the vehicle round at both ends."""
    from tests.generated_poses import generate_pose

    case = generate_pose("adjacent-aisles", index)
    result = plan(case.map, {"seed": 0})
    assert_drivable(result, case.map)
    witness = float(np.linalg.norm(np.diff(case.witness, axis=0), axis=1).sum())
    assert result.length <= witness


@pytest.mark.parametrize("radius", [2.2, 2.5, 2.8])
def test_a_bar_across_a_neighbouring_aisle_does_not_close_the_only_way(radius):
    """Aisles 3.6 apart, under 2R: the bar past the goal also crossed the start's aisle,
    the barred routes found no way at all, and the plan was answered infeasible."""
    m = {"bounds": {"x_min": 0, "x_max": 32, "y_min": 0, "y_max": 10.2}, "start": [5, 1.5],
         "goal": [12, 5.1], "robot_radius": 0.3, "start_heading": 0.0, "goal_heading": np.pi,
         "min_turning_radius": radius,
         "obstacles": [{"type": "polygon", "points": [[2, y], [22, y], [22, y + 0.6], [2, y + 0.6]]}
                       for y in (3.0, 6.6)]}
    assert_drivable(plan(m, {"seed": 0}), m)


def test_the_links_along_a_route_are_drawn_once_for_every_stub(monkeypatch):
    """The Dubins links between a route's own stations do not depend on the end poses: a
    plan that tries every stub draws them once per route (a tight L corridor with dense
    walls spent 5.5 s of its 15-17 s drawing them three times over)."""
    import collections

    from planner import turning
    from tests.generated_poses import generate_pose

    drawn, chains = collections.Counter(), []
    station_links, along_route = turning._station_links, turning._along_route

    def count_links(route, *args):
        drawn[id(route)] += 1
        return station_links(route, *args)

    def count_chains(route, *args):
        chains.append(id(route))
        return along_route(route, *args)

    monkeypatch.setattr(turning, "_station_links", count_links)
    monkeypatch.setattr(turning, "_along_route", count_chains)
    case = generate_pose("unreachable", 3)  # a U-turn in a dead end: every stub fails
    assert not plan(case.map, {"seed": 0}).feasible
    assert len(chains) > len(drawn) > 0
    assert set(drawn.values()) == {1} and set(chains) == set(drawn)


def test_joins_turn_the_vehicle_round_past_a_loop_at_each_end():
    """The barred routes are tried beside a grown route's candidate only where its joins
    turn the vehicle round beyond a loop at each end (2 LOOP more than the route's own
    turning): at one turn round (pi), random headings on clutter and office maps asked
    for them too, and a radius cost 2.64 times no pose over the pose benchmark."""
    from planner.shortest import Route
    from planner.turning import LOOP, TURNED_ROUND, _turned_round

    route = Route(10.0, np.zeros((2, 2)), 1, turning=1.0)

    def arcs(*sweeps: float) -> np.ndarray:  # rows (cx, cy, r, t0, sweep)
        return np.array([[0.0, 0.0, 1.0, 0.0, w] for w in sweeps]).reshape(-1, 5)

    assert TURNED_ROUND == 2 * LOOP
    below, above = 1.0 + TURNED_ROUND - 1e-6, 1.0 + TURNED_ROUND + 1e-6
    assert not _turned_round([(5.0, arcs(0.5 * below, -0.5 * below))], route)
    assert _turned_round([(5.0, arcs(0.5 * above, -0.5 * above))], route)
    # The shortest candidate is the one judged; no candidate, no route or no arcs: no.
    assert not _turned_round([(9.0, arcs(above)), (5.0, arcs(below))], route)
    assert not _turned_round([], route)
    assert not _turned_round([(5.0, arcs(above))], None)
    assert not _turned_round([(5.0, arcs())], route)


@pytest.mark.parametrize("index", range(12))
def test_a_reversal_in_one_aisle_turns_round_beyond_the_rows_no_longer_than_the_witness(index):
    """tests/generated_poses.py's same-aisle class: start and goal in one aisle narrower
    than 2R, facing opposite ways, the goal behind the start or ahead of it. Every route
    the chains followed ran from start to goal, along which no chain of Dubins curves
    turns the vehicle round: 9 of these 12 were answered infeasible. A chain round a
    turning circle (planner.turning._turning_circles) drives out of the aisle, round and
    back."""
    from tests.generated_poses import generate_pose

    case = generate_pose("same-aisle", index)
    result = plan(case.map, {"seed": 0})
    assert_drivable(result, case.map)
    witness = float(np.linalg.norm(np.diff(case.witness, axis=0), axis=1).sum())
    assert result.length <= witness


def test_turning_circles_come_from_a_far_patch_before_a_fourth_from_the_near_one():
    """A wall across the whole field parts its open space in two: of the first circles
    taken, three come from the side of start and goal and the next three from the far
    side, though the near side has more circles, all nearer."""
    from planner.maps import Map
    from planner.problem import guarded
    from planner.scene import build_scene
    from planner.turning import TURN_PER_PATCH, Clearance, _turning_circles

    m = Map.from_dict({
        "bounds": {"x_min": 0, "x_max": 40, "y_min": 0, "y_max": 20}, "start": [5, 5],
        "goal": [10, 15], "robot_radius": 0.5, "min_turning_radius": 2.0,
        "obstacles": [{"type": "polygon", "points": [[19, -1], [21, -1], [21, 21], [19, 21]]}]})
    local = m.normalized()
    clearance = Clearance.build(guarded(local, build_scene(local)), local.bounds,
                                local.min_turning_radius)
    centres = _turning_circles(local, clearance, local.start, local.goal)
    near = centres[:, 0] < 0.5
    assert near.sum() > TURN_PER_PATCH and (~near).sum() >= TURN_PER_PATCH
    assert near[:TURN_PER_PATCH].all() and not near[TURN_PER_PATCH:2 * TURN_PER_PATCH].any()


@pytest.mark.parametrize("index", range(20))
def test_a_reversal_in_one_aisle_turns_round_in_a_yard_of_stray_cells(index):
    """tests/generated_poses.py's stray-cells class: same-aisle's trip on an occupancy grid
    whose yard has stray occupied cells. Few points there keep R from everything: 5 of
    these 20 were answered infeasible and 2 drove further than the witness, when the turn
    round went through such a point; the search now looks for a circle of radius R whose
    rim keeps clear."""
    from tests.generated_poses import generate_pose

    case = generate_pose("stray-cells", index)
    result = plan(case.map, {"seed": 0})
    assert_drivable(result, case.map)
    witness = float(np.linalg.norm(np.diff(case.witness, axis=0), axis=1).sum())
    assert result.length <= witness


def _corridor_into_a_room(layout: str) -> tuple[dict, float]:
    """The one corridor, 2.2 wide wall to wall, from a yard (x < 10) into a room (past
    the corridor's end), start at x = 20 facing the room, goal at x = 5 in the yard facing
    away (radius 1.5, robot 0.3), as ``layout``: "walls" (thin blocks to the bounds),
    "blocks" (solid blocks 12 deep, the yard 30 wide), "long" (a corridor 40 long, the
    yard 50 wide and 71 high) or "grid" (free cells in 35 x 45 m of unknown ones); and
    the corridor's end."""
    poses = {"robot_radius": 0.3, "start_heading": 0.0, "goal_heading": np.pi,
             "min_turning_radius": 1.5}
    if layout == "grid":
        cells = np.full((350, 450), -1, np.int8)  # 0.1 m cells, unknown read as occupied
        for x0, x1, y0, y1 in ((0, 10, 12, 23), (10, 30, 16.4, 18.6), (30, 45, 12, 23)):
            cells[round(y0 * 10):round(y1 * 10), round(x0 * 10):round(x1 * 10)] = 0
        return {**poses, "start": [20, 17.5], "goal": [5, 17.5], "obstacles": [], "grid": {
            "resolution": 0.1, "origin": [0, 0], "width": 450, "height": 350,
            "data": cells.ravel().tolist()}}, 30.0
    end, lo, hi, x_min = {"walls": (30, 0, 11, 0), "blocks": (30, -12, 23, -20),
                          "long": (50, -30, 41, -40)}[layout]
    walls = [{"type": "polygon", "points": [[10, a], [end, a], [end, b], [10, b]]}
             for a, b in ((lo, 4.4), (6.6, hi))]
    return {**poses, "start": [20, 5.5], "goal": [5, 5.5], "obstacles": walls,
            "bounds": {"x_min": x_min, "x_max": end + 15, "y_min": lo, "y_max": hi}}, end


@pytest.mark.parametrize("layout", ["walls", "blocks", "long", "grid"])
def test_a_goal_behind_a_start_facing_into_a_room_is_reached_through_the_room(layout):
    """The way back to the goal passes the start: this was answered infeasible. Witness:
    into the room, a loop of 3/2 pi and a quarter turn back, out of the corridor. Past the
    thin walls, the places nearest as the crow flies lay inside the solid blocks or the
    grid's unknown cells, or round the goal, where the start cannot go without turning
    first: the room's were not among them."""
    m, end = _corridor_into_a_room(layout)
    result = plan(m, {"seed": 0})
    assert_drivable(result, m)
    radius, robot = m["min_turning_radius"], m["robot_radius"]
    turn = end + robot + 2 * radius + 0.1  # the loop's centre line, past the corridor
    assert result.length <= (turn - 20) + 2 * np.pi * radius + (turn - 2 * radius - 5)


def test_turning_circles_keep_clear_all_round_spread_apart_nearest_first():
    """_turning_circles on a field with a wall across its middle, a disc and a solid block:
    every circle's rim keeps clear of each obstacle and inside the bounds, none lies in
    the block (a rim there crosses no edge either), no two centres lie within TURN_SPREAD
    * R, at most TURN_CANDIDATES come back, and (the open space being one patch here) they
    come nearest to start and goal first."""
    from planner.kernels import segment_capsule_distance
    from planner.maps import Map
    from planner.problem import guarded
    from planner.scene import build_scene
    from planner.turning import TURN_CANDIDATES, TURN_SPREAD, Clearance, _turning_circles

    m = Map.from_dict({
        "bounds": {"x_min": 0, "x_max": 40, "y_min": 0, "y_max": 20}, "start": [5, 5],
        "goal": [35, 5], "robot_radius": 0.5, "min_turning_radius": 2.0,
        "obstacles": [{"x": 10, "y": 15, "r": 3},
                      {"type": "polygon", "points": [[19, 0], [21, 0], [21, 12], [19, 12]]},
                      {"type": "polygon", "points": [[26, 12], [38, 12], [38, 19], [26, 19]]}]})
    local = m.normalized()
    capsules = guarded(local, build_scene(local))
    radius = local.min_turning_radius
    clearance = Clearance.build(capsules, local.bounds, radius)
    centres = _turning_circles(local, clearance, local.start, local.goal)
    assert 1 < len(centres) <= TURN_CANDIDATES
    angles = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    rims = (centres[:, None] + radius * np.stack([np.cos(angles), np.sin(angles)], -1)
            ).reshape(-1, 2)
    gaps = segment_capsule_distance(rims, rims, capsules) - capsules[:, 4:]
    x_min, x_max, y_min, y_max = local.bounds
    assert (gaps >= 0).all()
    assert ((rims >= [x_min, y_min]) & (rims <= [x_max, y_max])).all()
    block = (rims[:, 0] > 26 / 40) & (rims[:, 0] < 38 / 40) & (rims[:, 1] > 12 / 40)
    assert not block.any()
    apart = np.hypot(*(centres[:, None] - centres[None]).transpose(2, 0, 1))
    assert (apart[np.triu_indices(len(centres), 1)] >= TURN_SPREAD * radius).all()
    trip = (np.linalg.norm(centres - local.start, axis=1)
            + np.linalg.norm(centres - local.goal, axis=1))
    assert (np.diff(trip) >= 0).all()
