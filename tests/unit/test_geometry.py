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
