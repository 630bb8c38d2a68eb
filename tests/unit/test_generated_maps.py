"""A fixed map of every generated class is solved at default settings on every seed run,
close to the exact shortest route and never longer than the route search's clear seed."""

import numpy as np
import pytest

from planner import plan
from planner.maps import Map
from tests.generated_maps import CLASSES, generate
from tests.unit.test_properties import dense_clearance, rounding

SEEDS = (0, 1)
# Issue 9's targets over the generated benchmark: worst and median length / exact shortest.
WORST_RATIO_BOUND = 1.05
MEDIAN_RATIO_BOUND = 1.005


@pytest.fixture(scope="module")
def results():
    return {(name, seed): plan(generate(name, 0), {"seed": seed})
            for name in CLASSES for seed in SEEDS}


@pytest.mark.parametrize("name", list(CLASSES))
def test_each_class_is_solved_on_every_seed(results, name):
    m = generate(name, 0)
    world = Map.from_dict(m)
    for seed in SEEDS:
        r = results[(name, seed)]
        assert r["optimality"]["status"] == "exact", (name, seed)
        assert r["feasible"], (name, seed)
        assert r["search"] == "route"
        ratio = r["optimality"]["length_ratio"]
        assert 1 - 1e-9 <= ratio <= WORST_RATIO_BOUND, (name, seed, ratio)
        assert r["convergence"][-1] <= r["convergence"][0]
        path = np.array(r["path"])
        assert dense_clearance(path, world.inflated) >= -rounding(path, world.scale)
        assert path[0].tolist() == m["start"] and path[-1].tolist() == m["goal"]
        route = np.array(r["optimality"]["path"])
        assert route[0].tolist() == m["start"] and route[-1].tolist() == m["goal"]


def test_median_ratio(results):
    ratios = [r["optimality"]["length_ratio"] for r in results.values() if r["feasible"]]
    assert np.median(ratios) <= MEDIAN_RATIO_BOUND
