"""Every solvable hard map is solved with default settings, close to the exact optimum."""

import numpy as np
import pytest

from planner import plan
from planner.maps import Map
from tests.hard_maps import SUITE
from tests.unit.test_properties import dense_clearance, rounding

SEEDS = (0, 1)
# Median over maps and seeds of length / exact shortest (docs/benchmarks.md has the table).
MEDIAN_RATIO_BOUND = 1.02


@pytest.fixture(scope="module")
def results():
    return {(name, seed): plan(m, {"seed": seed}) for name, m, _ in SUITE for seed in SEEDS}


@pytest.mark.parametrize(("name", "m", "solvable"), SUITE, ids=[s[0] for s in SUITE])
def test_each_map(results, name, m, solvable):
    inflated = Map.from_dict(m).inflated
    for seed in SEEDS:
        r = results[(name, seed)]
        if solvable:
            assert r.feasible, (name, seed)
            assert r.optimality.status == "exact"
            assert r.optimality.length_ratio >= 1 - 1e-9  # never beats the optimum
            path = r.path
            assert dense_clearance(path, inflated) >= -rounding(path, Map.from_dict(m).scale)
        else:
            assert not r.feasible and r.optimality.status == "no_path"
            assert r.path[0].tolist() == m["start"] and r.path[-1].tolist() == m["goal"]


def test_median_length_ratio(results):
    ratios = [r.optimality.length_ratio for r in results.values() if r.feasible]
    assert np.median(ratios) <= MEDIAN_RATIO_BOUND
