"""The fillet encoding: compiled against numpy, and drivable by construction."""

import numpy as np
import pytest

from planner.fillets import FilletEncoding
from planner.geometry import menger_curvature


def encoding(rng: np.random.Generator, k: int = 6, reserve=(0.0, 0.0)) -> FilletEncoding:
    base = np.cumsum(rng.uniform(0.05, 0.2, (k, 2)) * [1, rng.choice([-1, 1])], axis=0)
    return FilletEncoding(np.full(2 * k, -0.05), np.full(2 * k, 0.05), base, np.eye(2 * k),
                          rng.uniform(0.01, 0.05, k), np.zeros(2), base[-1] + 0.1, 0.03,
                          reserve)


@pytest.mark.parametrize("seed", range(5))
def test_compiled_corners_match_numpy(seed):
    rng = np.random.default_rng(seed)
    enc = encoding(rng, reserve=(0.001, 0.002))
    X = rng.uniform(-0.05, 0.05, (30, len(enc.lower)))
    fast, slow = enc.corners(X), enc.corners_reference(X)
    np.testing.assert_allclose(fast.paths, slow.paths, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.excess, slow.excess, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.radius, slow.radius, rtol=1e-12)
    np.testing.assert_allclose(fast.length, slow.length, rtol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_paths_without_excess_bend_no_tighter_than_their_radii(seed):
    """Where every arc fits its legs, the samples' Menger curvature never exceeds the
    tightest arc's (the straight legs join the arcs tangentially)."""
    rng = np.random.default_rng(seed)
    enc = encoding(rng)
    X = rng.uniform(-0.05, 0.05, (200, len(enc.lower)))
    c = enc.corners(X)
    fits = np.all(c.radius >= enc.radii * (1 - 1e-12), axis=1)
    assert fits.sum() > 10
    for i in np.flatnonzero(fits):
        path = enc.path(X[i])
        assert menger_curvature(path).max() <= 1.0 / enc.radii.min() * (1 + 1e-6)


def test_shortfall_is_reported_when_arcs_overlap():
    """Two sharp corners close together cannot both keep their radius: the shortfall says
    by how much the tighter falls short."""
    base = np.array([[1.0, 0.0], [1.0, 0.05]])
    enc = FilletEncoding(np.zeros(4), np.zeros(4), base, np.eye(4), np.full(2, 0.1),
                         np.zeros(2), np.array([0.0, 0.05]), 0.1)
    c = enc.corners(np.zeros((1, 4)))
    assert c.excess[0] > 1.0
    assert np.all(c.radius[0] < 0.1)


def test_a_heading_stub_keeps_the_first_segment_on_the_heading():
    base = np.array([[0.3, 0.0], [0.3, 0.5]])
    enc = FilletEncoding(np.zeros(4), np.zeros(4), base, np.eye(4), np.full(2, 0.1),
                         np.zeros(2), np.array([0.8, 0.5]), 0.1, (0.001, 0.0))
    path = enc.path(np.zeros(4))
    first = path[1] - path[0]
    assert abs(np.arctan2(first[1], first[0])) < 1e-12
    assert first[0] >= 0.001 - 1e-12
