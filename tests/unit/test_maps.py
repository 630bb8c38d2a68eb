import numpy as np
import pytest

from planner.maps import Map, MapError
from tests.maps import field_map


@pytest.mark.parametrize(
    ("kwargs", "code"),
    [
        ({"start": (-1.0, 50.0)}, "START_OUTSIDE_MAP"),
        ({"goal": (50.0, 101.0)}, "GOAL_OUTSIDE_MAP"),
        ({"obstacles": [(20.0, 80.0, 3.0)]}, "START_OCCUPIED"),
        ({"obstacles": [(10.0, 10.0, 1.0), (80.0, 21.0, 0.6)]}, "GOAL_OCCUPIED"),
        ({"goal": (20.0, 80.0)}, "INVALID_MAP"),
        ({"bounds": (0.0, 0.0, 0.0, 100.0)}, "INVALID_MAP"),
        ({"robot_radius": -1.0}, "INVALID_MAP"),
        ({"obstacles": [(50.0, 50.0, 0.0)]}, "INVALID_MAP"),
    ],
)
def test_validation_codes(kwargs, code):
    with pytest.raises(MapError) as err:
        Map.from_dict(field_map(**kwargs)).validate()
    assert err.value.code == code


def test_start_and_goal_too_close_for_the_bounds_are_told_apart_from_the_same_point():
    with pytest.raises(MapError, match="the same point"):
        Map.from_dict(field_map(goal=(20.0, 80.0))).validate()
    far = {"bounds": {"x_min": 0, "x_max": 1e10, "y_min": 0, "y_max": 10},
           "start": [1, 1], "goal": [9, 9]}
    with pytest.raises(MapError, match="11.3137 apart, within 1e-09 of") as err:
        Map.from_dict(far).validate()
    assert err.value.location == ("goal",)


def test_occupied_names_the_obstacle_and_counts_robot_radius():
    # The goal is 1.0 from obstacle 1's centre: clear of r = 0.8 unless the robot adds 0.5.
    m = field_map([(10, 10, 1), (81, 20, 0.8)], robot_radius=0.5)
    with pytest.raises(MapError, match="obstacle 1"):
        Map.from_dict(m).validate()
    Map.from_dict(field_map([(10, 10, 1), (81, 20, 0.8)], robot_radius=0.1)).validate()


def test_normalized_keeps_shape():
    m = Map.from_dict(field_map([(50, 50, 10)], bounds=(-5000.0, 5000.0, 2000.0, 4000.0),
                                start=(-4000, 3000), goal=(4000, 3100)))
    n = m.normalized()
    assert n.bounds == pytest.approx((0, 1, 0, 0.2))
    assert n.start * m.scale + m.origin == pytest.approx(m.start)
    assert n.obstacles[0, 2] == pytest.approx(10 / 10000)
    assert np.hypot(*(n.goal - n.start)) * m.scale == pytest.approx(np.hypot(8000, 100))


@pytest.mark.parametrize(
    ("bounds", "loc"),
    [
        ((-1e308, 1e308, -1e308, 1e308), ("bounds",)),  # the span overflows to inf
        ((0.0, 1e308, 0.0, 1e308), ("bounds",)),
        ((0.0, 5e-324, 0.0, 1.0), ("bounds", "x_max")),
        ((0.0, 1.0, 0.0, 1e-120), ("bounds", "y_max")),
        ((1e6, 1e6 + 1e-5, 0.0, 1.0), ("bounds", "x_max")),  # below the coordinates' resolution
    ],
)
def test_spans_that_overflow_or_are_too_small_are_invalid(bounds, loc):
    x0, x1, y0, y1 = bounds
    m = field_map(bounds=bounds, start=(x0, y0), goal=(x1, y1))
    with pytest.raises(MapError) as err:
        Map.from_dict(m).validate()
    assert err.value.code == "INVALID_MAP" and err.value.location == loc


@pytest.mark.parametrize("span", [1e100, 1e-100])
def test_the_extreme_spans_allowed_are_planned_like_a_unit_map(span):
    from planner import plan

    def scaled(s: float) -> dict:
        return field_map([(0.5 * s, 0.5 * s, 0.1 * s)], bounds=(0.0, s, 0.0, s),
                         start=(0.2 * s, 0.8 * s), goal=(0.8 * s, 0.2 * s),
                         robot_radius=0.0)

    Map.from_dict(scaled(span)).validate()
    settings = {"population": 20, "iterations": 30, "seed": 1}
    unit, far = plan(scaled(1.0), settings), plan(scaled(span), settings)
    assert far.feasible and far.optimality.status == "exact"
    assert far.length / span == pytest.approx(unit.length, rel=1e-9)
