import numpy as np
import pytest

from planner.geometry import (
    frame_angle,
    from_frame,
    menger_curvature,
    polyline_lengths,
    segment_point_distance,
    to_frame,
)
from tests import fitness_oracle as oracle


def test_rotation_round_trip_and_goal_on_x_axis():
    rng = np.random.default_rng(0)
    start, goal = np.array([20.0, 80.0]), np.array([80.0, 20.0])
    theta = frame_angle(start, goal)
    assert theta == pytest.approx(-np.pi / 4)
    local_goal = to_frame(goal, start, theta)
    assert local_goal == pytest.approx([np.hypot(60, 60), 0.0])
    pts = rng.normal(size=(50, 2)) * 100
    assert from_frame(to_frame(pts, start, theta), start, theta) == pytest.approx(pts)


def test_segment_point_distance_analytic_cases():
    a = np.array([[0.0, 0.0]])
    b = np.array([[10.0, 0.0]])
    c = np.array([[5.0, 3.0], [-4.0, 3.0], [13.0, -4.0], [7.0, 0.0]])
    d = segment_point_distance(a, b, c)
    assert d.shape == (4, 1)
    assert d[:, 0] == pytest.approx([3.0, 5.0, 5.0, 0.0])


def test_segment_point_distance_is_the_numpy_oracle_to_the_last_bit():
    rng = np.random.default_rng(3)
    c = rng.uniform(-1, 2, (37, 2))
    for shape in [(0,), (1,), (50,), (4, 9)]:
        a = rng.uniform(0, 1, (*shape, 2))
        b = a + rng.normal(0, 0.3, a.shape) * rng.choice([0.0, 1.0], (*shape, 1))
        got = segment_point_distance(a, b, c)
        assert got.shape == (37, *shape)
        assert np.array_equal(got, oracle.segment_point_distance(a, b, c))
    line = np.broadcast_to(a[0, 0], b.shape)  # a broadcast view, as callers pass
    assert np.array_equal(segment_point_distance(line, b, c),
                          oracle.segment_point_distance(line, b, c))


def test_degenerate_segment_is_point_distance():
    a = b = np.array([[1.0, 1.0]])
    assert segment_point_distance(a, b, np.array([[4.0, 5.0]]))[0, 0] == pytest.approx(5.0)


def test_straight_length_and_zero_curvature():
    path = np.linspace([0.0, 0.0], [3.0, 4.0], 11)
    assert polyline_lengths(path) == pytest.approx(5.0)
    assert np.allclose(menger_curvature(path), 0.0)


def test_curvature_of_a_circle_is_inverse_radius():
    t = np.linspace(0, np.pi, 200)
    path = np.stack([7 * np.cos(t), 7 * np.sin(t)], axis=1)
    assert menger_curvature(path) == pytest.approx(np.full(198, 1 / 7), rel=1e-6)
