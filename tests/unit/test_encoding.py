import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.encoding import make_encoding, route_encoding, spline_basis
from planner.maps import Map
from tests.maps import field_map


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 40), st.integers(0, 2**32 - 1))
def test_spline_basis_reproduces_scipy_spline(count, seed):
    """scipy's CubicSpline is the oracle: every knot count (its special cases at two and
    three knots), uneven spacing, and dense points on and between the knots."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(seed)
    knots = np.cumsum(rng.uniform(1e-3, 1.0, count))
    dense = np.sort(np.concatenate([knots, rng.uniform(knots[0], knots[-1], 50)]))
    values = rng.normal(size=(count, 2))
    basis = spline_basis(knots, dense)
    expected = CubicSpline(knots, values)(dense)
    scale = np.abs(expected).max() + 1.0
    assert np.abs(basis @ values - expected).max() <= 1e-9 * scale
    # A knot's own value exactly (the last knot ends the last cubic, as in scipy).
    on_knots = np.searchsorted(dense, knots[:-1])
    assert np.array_equal(basis[on_knots], np.eye(count)[:-1])


def numpy_basis(knots: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """The spline basis in numpy, as planner.encoding had it before it was compiled: the
    compiled one's oracle, to the bit."""
    x = np.asarray(knots, float)
    k = len(x)
    h = np.diff(x)
    eye = np.eye(k)
    slope = np.diff(eye, axis=0) / h[:, None]
    if k == 2:
        s = np.stack([slope[0], slope[0]])
    else:
        M, rhs = np.zeros((k, k)), np.empty((k, k))
        if k == 3:
            M[0, :2], M[1], M[2, 1:] = 1.0, (h[1], 2.0 * (h[0] + h[1]), h[0]), 1.0
            rhs[0] = 2.0 * slope[0]
            rhs[1] = 3.0 * (h[0] * slope[1] + h[1] * slope[0])
            rhs[2] = 2.0 * slope[1]
        else:
            inner = np.arange(1, k - 1)
            M[inner, inner - 1] = h[1:]
            M[inner, inner] = 2.0 * (h[:-1] + h[1:])
            M[inner, inner + 1] = h[:-1]
            rhs[1:-1] = 3.0 * (h[1:, None] * slope[:-1] + h[:-1, None] * slope[1:])
            d0, d1 = x[2] - x[0], x[-1] - x[-3]
            M[0, :2] = h[1], d0
            rhs[0] = ((h[0] + 2.0 * d0) * h[1] * slope[0] + h[0] ** 2 * slope[1]) / d0
            M[-1, -2:] = d1, h[-2]
            rhs[-1] = (h[-1] ** 2 * slope[-2] + (2.0 * d1 + h[-1]) * h[-2] * slope[-1]) / d1
        s = np.linalg.solve(M, rhs)
    t = (s[:-1] + s[1:] - 2.0 * slope) / h[:, None]
    c3, c2 = t / h[:, None], (slope - s[:-1]) / h[:, None] - t
    i = np.clip(np.searchsorted(x, dense, side="right") - 1, 0, k - 2)
    u = (np.asarray(dense, float) - x[i])[:, None]
    return ((c3[i] * u + c2[i]) * u + s[:-1][i]) * u + eye[i]


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 40), st.integers(0, 2**32 - 1), st.sampled_from([1e-6, 1e-3, 1.0]))
def test_the_compiled_spline_basis_is_numpys_to_the_bit(count, seed, smallest):
    """Every knot count, spacings down to ``smallest``, dense points on, between and past
    the knots: the same bits (a square taken as h * h rather than numpy's pow differed in
    the last bit once in some thousand bases)."""
    rng = np.random.default_rng(seed)
    knots = np.cumsum(rng.uniform(smallest, 1.0, count))
    dense = np.sort(np.concatenate([knots, rng.uniform(knots[0] - 0.1, knots[-1] + 0.1, 60)]))
    assert np.array_equal(spline_basis(knots, dense).view(np.int64),
                          numpy_basis(knots, dense).view(np.int64))


def test_the_compiled_spline_basis_takes_its_end_squares_as_numpy_does():
    """20,000 small bases to the bit: numpy's pow squares a spacing differently from h * h
    about once in a thousand, and that changed about one basis in 3,000."""
    rng = np.random.default_rng(0)
    for _ in range(20_000):
        count = int(rng.integers(4, 12))
        knots = np.cumsum(rng.uniform(1e-3, 1.0, count))
        dense = np.linspace(knots[0], knots[-1], 30)
        assert np.array_equal(spline_basis(knots, dense).view(np.int64),
                              numpy_basis(knots, dense).view(np.int64))


def test_route_samples_are_linspace_per_interval():
    m = Map.from_dict(field_map())
    line = np.array([m.start, [50.0, 80.0], m.goal])
    total = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
    stations = np.array([0.0, 0.2, 0.5, 0.9, 1.0]) * total
    counts = np.array([3, 7, 5, 4])
    encoding = route_encoding(m, line, stations, counts)
    t = stations / total
    dense = np.concatenate([np.linspace(t[i], t[i + 1], c, endpoint=False)
                            for i, c in enumerate(counts)] + [[1.0]])
    assert np.array_equal(encoding.basis, spline_basis(t, dense))
    assert list(encoding.knot_index) == [0, 3, 10, 15, 19]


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


def test_route_encoding_is_linear_and_hits_its_knots():
    from planner.encoding import route_counts, route_encoding, route_path_samples

    m = Map.from_dict(field_map(start=(10, 10), goal=(90, 30)))
    line = np.array([m.start, [40.0, 60.0], [70.0, 50.0], m.goal])
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    stations = np.array([0.0, 10.0, s[1], 60.0, s[2], s[3] - 5.0, s[3]])
    enc = route_encoding(m, line, stations, route_counts(stations, 20),
                         two_way=np.array([10.0]))
    assert len(enc.var_knot) == enc.nodes + 1  # one knot also moves along the route
    X = np.random.default_rng(0).normal(size=(5, len(enc.var_knot)))
    knots = enc.knots(X)
    assert enc.decode(X) == pytest.approx(enc.basis @ knots)
    assert enc.decode(X)[:, enc.knot_index] == pytest.approx(knots)
    assert enc.decode(2 * X) - enc.decode(np.zeros_like(X)) == pytest.approx(
        2 * (enc.decode(X) - enc.decode(np.zeros_like(X))))
    zero = enc.knots(np.zeros((1, len(enc.var_knot))))[0]
    assert zero[[2, 4]] == pytest.approx(line[[1, 2]])  # stations at the route's vertices
    assert enc.basis.shape[0] <= route_path_samples(enc.nodes, 20)
    moved = knots[:, 1:-1] - zero[1:-1]
    normals = enc.directions[: enc.nodes]
    along = np.einsum("nkd,kd->nk", moved, np.stack([normals[:, 1], -normals[:, 0]], axis=1))
    assert np.abs(along[:, 1:]) == pytest.approx(0.0, abs=1e-12)  # only the two-way knot
