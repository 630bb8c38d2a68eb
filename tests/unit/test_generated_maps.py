"""A fixed map of every generated class (its first with a path) is solved at default
settings on every seed run, close to the exact shortest route and never longer than the
route search's clear seed."""

import numpy as np
import pytest

from planner import plan
from planner.maps import Map
from tests.generated_maps import CLASSES, generate
from tests.unit.test_properties import dense_clearance, rounding

SEEDS = (0, 1)
# The targets over the generated benchmark: worst and median length / exact shortest.
WORST_RATIO_BOUND = 1.05
MEDIAN_RATIO_BOUND = 1.005


# The first map of each class with a path: map 0, but big robots seal some maps.
FIRST_WITH_PATH = {"big-robot": 1}


@pytest.fixture(scope="module")
def maps():
    return {name: generate(name, FIRST_WITH_PATH.get(name, 0)) for name in CLASSES}


@pytest.mark.parametrize("name, first", FIRST_WITH_PATH.items())
def test_the_maps_passed_over_are_sealed(name, first):
    for index in range(first):
        r = plan(generate(name, index), {"seed": 0, "iterations": 1})
        assert r.optimality.status == "no_path" and not r.feasible, (name, index)


@pytest.fixture(scope="module")
def results(maps):
    return {(name, seed): plan(maps[name], {"seed": seed})
            for name in CLASSES for seed in SEEDS}


@pytest.mark.parametrize("name", list(CLASSES))
def test_each_class_is_solved_on_every_seed(maps, results, name):
    m = maps[name]
    world = Map.from_dict(m)
    for seed in SEEDS:
        r = results[(name, seed)]
        assert r.optimality.status == "exact", (name, seed)
        assert r.feasible, (name, seed)
        assert r.search == "route"
        ratio = r.optimality.length_ratio
        assert 1 - 1e-9 <= ratio <= WORST_RATIO_BOUND, (name, seed, ratio)
        assert r.convergence[-1] <= r.convergence[0]
        path = np.array(r.path)
        assert dense_clearance(path, world.inflated) >= -rounding(path, world.scale)
        assert path[0].tolist() == m["start"] and path[-1].tolist() == m["goal"]
        route = np.array(r.optimality.path)
        assert route[0].tolist() == m["start"] and route[-1].tolist() == m["goal"]


def test_median_ratio(results):
    ratios = [r.optimality.length_ratio for r in results.values() if r.feasible]
    assert np.median(ratios) <= MEDIAN_RATIO_BOUND


# Maps that failed before a fix, of classes whose first map the test above plans: the
# margin route kept round a disc where the exact route threads a slit (1.73 times the
# shortest); a channel whose margin route's coarse arcs cut the inner disc (the 1-D
# fallback came back infeasible); the same channel with a node count given, whose frame
# only more samples per interval can make clear; warehouse aisles narrower than a grid
# cell among more than 200 discs (yardstick skipped, the 1-D search infeasible), and one
# with 3e-5 of the map to spare that only the tightest margin follows (1.31); doors with
# 1e-6 to 1e-5 of the map to spare that no margin fitted (the 1-D fallback infeasible);
# dead-end aisles whose yardstick needed more than 200 discs (skipped, 1-D infeasible).
@pytest.mark.parametrize("name, index, settings", [
    ("angled-slit", 1, {}), ("channel", 0, {}), ("channel", 0, {"nodes": 12}),
    ("channel", 4, {"nodes": 6}), ("warehouse", 1, {}), ("warehouse", 2, {}),
    ("doors", 4, {}), ("doors", 8, {}), ("dead-end", 2, {}), ("dead-end", 9, {})])
def test_maps_that_once_failed(name, index, settings):
    for seed in SEEDS:
        r = plan(generate(name, index), {"seed": seed, **settings})
        assert r.feasible and r.search == "route", (name, index, seed)
        assert r.optimality.length_ratio <= 1.01, (name, index, seed)
        if "nodes" in settings:
            assert r.nodes == settings["nodes"]
