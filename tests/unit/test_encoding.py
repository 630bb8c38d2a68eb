import numpy as np
import pytest

from planner.encoding import make_encoding, spline_basis
from planner.maps import Map
from tests.maps import field_map


def test_spline_basis_reproduces_scipy_spline():
    from scipy.interpolate import CubicSpline

    knots = np.linspace(0, 1, 6)
    dense = np.linspace(0, 1, 41)
    y = np.random.default_rng(1).normal(size=6)
    assert spline_basis(knots, dense) @ y == pytest.approx(CubicSpline(knots, y)(dense))


@pytest.mark.parametrize("search", ["1d", "2d"])
def test_decode_population_starts_and_ends_on_the_end_points(search):
    m = Map.from_dict(field_map())
    enc = make_encoding(m, search, nodes=4, samples_per_segment=10)
    X = enc.lower + np.random.default_rng(0).random((7, len(enc.lower))) * (enc.upper - enc.lower)
    paths = enc.decode(X)
    assert paths.shape == (7, 51, 2)
    assert paths[:, 0] == pytest.approx(np.broadcast_to(m.start, (7, 2)))
    assert paths[:, -1] == pytest.approx(np.broadcast_to(m.goal, (7, 2)))
    assert np.all(paths[:, ::10] == pytest.approx(enc.knots(X)))


def test_1d_zero_offsets_is_the_straight_segment_and_ranges_stay_in_bounds():
    m = Map.from_dict(field_map(start=(10, 10), goal=(90, 30)))
    enc = make_encoding(m, "1d", nodes=3, samples_per_segment=10)
    straight = enc.decode(np.zeros((1, 3)))[0]
    t = np.linspace(0, 1, 41)[:, None]
    assert straight == pytest.approx(m.start + t * (m.goal - m.start))
    for bound in (enc.lower, enc.upper):
        knots = enc.knots(bound[None])[0]
        assert np.all(knots >= -1e-9) and np.all(knots <= 100 + 1e-9)
        assert np.isclose(knots, 0).any() or np.isclose(knots, 100).any()
