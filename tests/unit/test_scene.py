"""The capsule scene: its exact distance tests against independent numpy ones, and what it holds."""

import numpy as np
import pytest

from planner import kernels
from planner.maps import Map
from planner.scene import SceneSummary, build_scene, edge_radius


def oracle_segment_distance(a, b, p, q, samples=2001):
    """Segment-to-segment distance by the closed form's pieces, checked densely below."""
    def point_segment(x, s0, s1):
        d = s1 - s0
        len2 = d @ d
        t = 0.0 if len2 == 0 else np.clip((x - s0) @ d / len2, 0.0, 1.0)
        return np.linalg.norm(x - s0 - t * d)

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    d, e = b - a, q - p
    c1, c2 = cross(d, p - a), cross(d, q - a)
    c3, c4 = cross(e, a - p), cross(e, b - p)
    if c1 * c2 < 0 and c3 * c4 < 0:
        return 0.0
    return min(point_segment(p, a, b), point_segment(q, a, b),
               point_segment(a, p, q), point_segment(b, p, q))


def test_segment_capsule_distance_is_the_closed_form_and_a_dense_sampling():
    rng = np.random.default_rng(0)
    capsules = np.column_stack([rng.uniform(0, 1, (40, 4)), rng.uniform(0.01, 0.1, 40)])
    capsules[:10, 2:4] = capsules[:10, :2]  # discs
    a, b = rng.uniform(0, 1, (10, 2)), rng.uniform(0, 1, (10, 2))
    got = kernels.segment_capsule_distance(a, b, capsules)
    t = np.linspace(0.0, 1.0, 401)
    for j, c in enumerate(capsules):
        for k in range(len(a)):
            want = oracle_segment_distance(a[k], b[k], c[:2], c[2:4])
            assert got[j, k] == pytest.approx(want, abs=1e-12)
            # Independent: the segment's dense points against the capsule's.
            pts = a[k] + t[:, None] * (b[k] - a[k])
            cps = c[:2] + t[:, None] * (c[2:4] - c[:2])
            dense = np.min(np.linalg.norm(pts[:, None] - cps[None], axis=2))
            spacing = (np.linalg.norm(b[k] - a[k]) + np.linalg.norm(c[2:4] - c[:2])) / 400
            assert dense - spacing <= got[j, k] <= dense + 1e-12


def test_disc_rows_score_exactly_as_discs():
    rng = np.random.default_rng(1)
    discs = np.column_stack([rng.uniform(0, 1, (20, 2)), rng.uniform(0.01, 0.1, 20)])
    capsules = np.column_stack([discs[:, :2], discs[:, :2], discs[:, 2]])
    a, b = rng.uniform(0, 1, (50, 2)), rng.uniform(0, 1, (50, 2))
    assert np.array_equal(kernels.segment_capsule_distance(a, b, capsules),
                          kernels.segment_point_distance(a, b, discs[:, :2]))
    path = rng.uniform(0, 1, (60, 2))
    assert kernels.path_metrics(path, capsules, (0, 1, 0, 1)) == \
        kernels.path_metrics(path, discs, (0, 1, 0, 1))


@pytest.mark.parametrize("seed", range(5))
def test_arcs_clear_agrees_with_dense_points_on_the_arc(seed):
    rng = np.random.default_rng(seed)
    capsules = np.column_stack([rng.uniform(0, 1, (15, 4)), rng.uniform(0.01, 0.05, 15)])
    capsules[:4, 2:4] = capsules[:4, :2]
    arcs = np.column_stack([rng.uniform(0.2, 0.8, (200, 2)), rng.uniform(0.02, 0.3, 200),
                            rng.uniform(-np.pi, np.pi, 200), rng.uniform(0, 2 * np.pi, 200)])
    got = kernels.arcs_clear(arcs, capsules)
    theta = np.linspace(0.0, 1.0, 4001)
    for arc, clear in zip(arcs, got, strict=True):
        angles = arc[3] + theta * arc[4]
        pts = arc[:2] + arc[2] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        rim = kernels.segment_capsule_distance(pts, pts, capsules) - capsules[:, 4:5]
        dense_clear = rim.min() >= 0.0
        if dense_clear != clear:  # only within the sampling's resolution of a touch
            assert abs(rim.min()) < arc[2] * arc[4] / 4000 * 2


def test_ray_entries_agree_with_dense_steps():
    rng = np.random.default_rng(2)
    capsules = np.column_stack([rng.uniform(0, 1, (20, 4)), rng.uniform(0.01, 0.05, 20)])
    capsules[:5, 2:4] = capsules[:5, :2]
    points = rng.uniform(0, 1, (100, 2))
    angle = rng.uniform(0, 2 * np.pi, 100)
    dirs = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    got = kernels.ray_entries(points, dirs, capsules, 0.5)
    steps = np.linspace(0.0, 0.5, 5001)
    for p, d, t in zip(points, dirs, got, strict=True):
        pts = p + steps[:, None] * d
        rim = (kernels.segment_capsule_distance(pts, pts, capsules) - capsules[:, 4:5]).min(axis=0)
        inside = np.flatnonzero(rim <= 0.0)
        want = steps[inside[0]] if len(inside) else 0.5
        assert t == pytest.approx(want, abs=0.5 / 5000 + 1e-12)


def test_a_scene_holds_every_kind_once():
    occupied = np.zeros((4, 5), int)
    occupied[1:3, 1:3] = 100
    m = Map.from_dict({
        "start": [0.2, 0.2], "goal": [4.8, 3.8], "robot_radius": 0.1,
        "obstacles": [{"x": 4, "y": 1, "r": 0.3},
                      {"type": "polygon", "points": [[3, 3], [3.5, 3], [3.5, 3.5]]}],
        "grid": {"resolution": 1.0, "origin": [0, 0], "width": 5, "height": 4,
                 "data": occupied.ravel().tolist()}})
    m.validate()
    scene = build_scene(m)
    assert m.bounds == (0.0, 5.0, 0.0, 4.0)  # the grid's extent
    assert scene.summary == SceneSummary(discs=1, polygons=1, grid_cells=4, edges=7,
                                         vertices=7, covered_discs=0)
    assert scene.capsules[0].tolist() == [4, 1, 4, 1, 0.4]
    assert np.all(scene.capsules[1:, 4] == edge_radius(m))
    assert scene.units == 3  # a disc, a polygon, one set of grid edges
    # Every capsule end is a circle of the capsule's radius at that point.
    for side, cols in ((0, [0, 1]), (1, [2, 3])):
        assert np.allclose(scene.circles[scene.ends[:, side], :2], scene.capsules[:, cols])


def test_inner_corners_of_concave_polygons_are_reflex_in_either_orientation():
    u_shape = [[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]]
    for points in (u_shape, u_shape[::-1]):
        m = Map.from_dict({"bounds": {"x_min": -5, "x_max": 8, "y_min": -5, "y_max": 8},
                           "start": [-4, -4], "goal": [7, 7], "robot_radius": 0.1,
                           "obstacles": [{"type": "polygon", "points": points},
                                         {"type": "polygon",
                                          "points": [[5, 5], [6, 5], [6, 6]]}]})
        scene = build_scene(m)
        reflex = {tuple(c[:2]) for c, r in zip(scene.circles, scene.reflex, strict=True) if r}
        assert reflex == {(2.0, 1.0), (1.0, 1.0)}
