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
