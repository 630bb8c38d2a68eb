"""Discs no path can meet are left out, and nothing a path can meet goes with them."""

import numpy as np
import pytest
import shapely

from planner.kernels import covered_discs
from planner.maps import COVER_SLACK, Map
from planner.objectives import path_metrics, touching
from planner.plan import plan
from planner.scene import build_scene
from tests.generated_maps import CLASSES as DISC_CLASSES
from tests.generated_maps import generate
from tests.generated_piles import CLASSES as PILES
from tests.generated_piles import pile
from tests.maps import field_map

BOX = (0.0, 1.0, 0.0, 1.0)


def test_inside_another_identical_and_outside_the_bounds():
    discs = np.array([[0.5, 0.5, 0.2],  # kept
                      [0.5, 0.5, 0.1],  # inside the first
                      [0.5, 0.5, 0.2],  # the first again: the later of the two goes
                      [0.1, 0.5, 0.05],  # alone: kept
                      [2.0, 2.0, 0.1],  # beyond the bounds
                      [1.05, 0.5, 0.1]])  # half beyond the bounds, half in: kept
    assert covered_discs(discs, BOX, 1e-9).tolist() == [False, True, True, False, True, False]


def test_a_rim_held_by_others_goes_but_not_one_they_only_touch():
    ring = [(0.5 + 0.1 * np.cos(a), 0.5 + 0.1 * np.sin(a), 0.08)
            for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    inner = (0.5, 0.5, 0.1)  # its rim runs through the ring, deep inside it
    assert covered_discs(np.array([inner, *ring]), BOX, 1e-9).tolist() == [True] + [False] * 12
    # Two discs that meet the middle one's rim only where they touch each other do not
    # hold it: the point between them is open.
    pair = np.array([[0.5, 0.5, 0.1], [0.4, 0.5, 0.1], [0.6, 0.5, 0.1]])
    assert not covered_discs(pair, BOX, 1e-9).any()


def test_empty_and_single():
    assert covered_discs(np.zeros((0, 3)), BOX, 1e-9).shape == (0,)
    assert covered_discs(np.array([[0.5, 0.5, 0.1]]), BOX, 1e-9).tolist() == [False]


def _disc_polygons(discs: np.ndarray) -> list:
    """Discs as polygons that hold them (vertices a little outside the rim)."""
    segments = 64
    grow = 1.0 / np.cos(np.pi / (4 * segments))
    return [shapely.Point(x, y).buffer(r * grow, quad_segs=segments) for x, y, r in discs]


def _reachable(m: Map, discs: np.ndarray):
    """The part of the bounds clear of ``discs`` that holds the start."""
    x_min, x_max, y_min, y_max = m.bounds
    free = shapely.box(x_min, y_min, x_max, y_max).difference(
        shapely.union_all(_disc_polygons(discs)))
    start = shapely.Point(*m.start)
    parts = getattr(free, "geoms", [free])
    return next(p for p in parts if p.distance(start) < 1e-9 * m.scale)


CASES = ([("pile", name, 600, seed) for name in PILES for seed in range(3)]
         + [("generated", name, None, index) for name in sorted(DISC_CLASSES)
            for index in range(2)])


@pytest.mark.parametrize(("source", "name", "count", "seed"), CASES,
                         ids=[f"{c[1]}-{c[3]}" for c in CASES])
def test_free_space_round_the_start_stays_as_it_was(source, name, count, seed):
    """The oracle is shapely: with only the kept discs, the start's free region holds no
    point of a dropped disc and has the area it had with all of them."""
    body = pile(name, count, seed) if source == "pile" else generate(name, seed)
    m = Map.from_dict(body)
    m.validate()
    kept = m.without_covered_discs()
    dropped = covered_discs(m.inflated, m.bounds, COVER_SLACK * m.scale)
    assert kept.covered_discs == dropped.sum() == len(m.obstacles) - len(kept.obstacles)
    if source == "pile" and name != "cells":
        assert dropped.mean() > 0.5, "the piles are mostly covered"
    if not dropped.any():
        return
    before, after = _reachable(m, m.inflated), _reachable(m, kept.inflated)
    assert after.area == pytest.approx(before.area, rel=1e-6, abs=1e-9 * m.scale ** 2)
    gone = m.inflated[dropped]
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    inside = np.concatenate([
        gone[:, :2],
        (gone[:, None, :2] + 0.99 * gone[:, None, 2:3]
         * np.stack([np.cos(angles), np.sin(angles)], axis=1)).reshape(-1, 2)])
    assert not shapely.contains_xy(after, inside[:, 0], inside[:, 1]).any()


def test_scene_and_request_indexes_follow_the_kept_discs():
    m = Map.from_dict(field_map([(50, 50, 10), (30, 30, 2), (50, 50, 5), (70, 70, 3)]))
    kept = m.without_covered_discs()
    assert kept.obstacles.tolist() == [[50, 50, 10], [30, 30, 2], [70, 70, 3]]
    assert kept.disc_index.tolist() == [0, 1, 3]
    assert kept.normalized().covered_discs == 1
    assert build_scene(kept).summary.covered_discs == 1


@pytest.mark.parametrize("name", sorted(PILES))
def test_a_pile_of_ten_thousand_plans_clear_of_every_disc(name):
    """Planned on the kept discs, judged against all 10,000."""
    body = pile(name, 10_000)
    result = plan(body, {"population": 20, "iterations": 60, "seed": 3})
    assert result.feasible, result.violations
    assert result.scene.covered_discs > 0
    m = Map.from_dict(body)
    metrics = path_metrics(np.array(result.path), build_scene(m).capsules, m.bounds)
    assert metrics["min_clearance"] >= -touching(m.bounds)
