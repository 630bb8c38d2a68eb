"""The exact shortest path among discs on analytic cases, and its consistency."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.shortest import (
    ARC_STEP,
    chord_depth,
    raster_chain,
    shortest_chain,
    shortest_route,
)
from tests.unit.test_properties import dense_clearance

FIELD = (0.0, 100.0, 0.0, 100.0)


def route(start, goal, discs, bounds=FIELD):
    return shortest_route(np.array(start, float), np.array(goal, float),
                          np.array(discs, float).reshape(-1, 3), bounds)


def test_no_obstacle_and_an_obstacle_off_the_line_give_the_straight_segment():
    assert route((20, 80), (80, 20), []).length == pytest.approx(np.hypot(60, 60))
    assert route((20, 80), (80, 20), [(10, 10, 5)]).length == pytest.approx(np.hypot(60, 60))


@pytest.mark.parametrize("apart", [4e-6, 2e-7])
def test_start_and_goal_a_hair_apart_round_a_disc_still_have_a_route(apart):
    """Start and goal within np.isclose of each other once merged into one graph node,
    which left the goal unreachable: the yardstick said no_path beside a clear path."""
    start, goal = np.array([0.5, 0.4]), np.array([0.5 + apart, 0.4])
    r = apart / 10
    found = shortest_route(start, goal, np.array([[0.5 + apart / 2, 0.4, r]]), (0, 1, 0, 1))
    assert found is not None
    d = apart / 2  # a tangent from either end and the arc between them
    arc = r * (np.pi - 2 * np.arccos(r / d))
    assert found.length == pytest.approx(2 * np.sqrt(d**2 - r**2) + arc, rel=1e-9)


def test_disc_straddling_the_line():
    R, d = 10.5, np.hypot(30, 30)
    r = route((20, 80), (80, 20), [(50, 50, R)])
    assert r.length == pytest.approx(2 * np.sqrt(d**2 - R**2) + R * (np.pi - 2 * np.arccos(R / d)))
    assert r.arcs == 1


def test_polyline_is_clear_and_as_long_as_the_route():
    discs = np.array([(50, 50, 10), (35, 62, 6), (66, 37, 7), (52, 75, 5)], float)
    r = route((20, 80), (80, 20), discs)
    sagitta = discs[:, 2].max() * (1 - np.cos(np.pi / 64))  # arcs are drawn as chords
    assert dense_clearance(r.polyline, discs) >= -sagitta - 1e-9
    poly = np.linalg.norm(np.diff(r.polyline, axis=0), axis=1).sum()
    assert poly == pytest.approx(r.length, rel=2e-3)  # arcs sampled as chords
    assert poly <= r.length + 1e-9


@pytest.mark.parametrize("max_sagitta", [1e-2, 1e-4, 1e-6])
def test_arcs_keep_to_the_sagitta_asked_for_down_to_a_floor(max_sagitta):
    discs = np.array([(50, 50, 30), (50, 95, 3)], float)
    r = shortest_route(np.array([15.0, 50.0]), np.array([85.0, 50.0]), discs, FIELD,
                       max_sagitta=max_sagitta)
    # A chord's midpoint is its deepest point: the rim's loss to the chords is their sagitta.
    mid = 0.5 * (r.polyline[:-1] + r.polyline[1:])
    depth = discs[0, 2] - np.hypot(*(mid - discs[0, :2]).T)
    floor = discs[0, 2] * (1 - np.cos(ARC_STEP / 64))  # chords at least ARC_STEP / 32 apart
    assert 0.0 < depth.max() <= max(max_sagitta, floor) * (1 + 1e-6)
    # What the lazy search allows for, the floor included.
    assert depth.max() <= chord_depth(discs[0, 2], max_sagitta) * (1 + 1e-6)
    assert len(r.polyline) < 32 * np.pi / ARC_STEP + 10
    assert np.linalg.norm(np.diff(r.polyline, axis=0), axis=1).sum() <= r.length + 1e-9


def test_overlapping_discs_act_as_one_wall():
    # Two discs overlapping across the line: no way between them, round the outside.
    hair = route((10, 50), (90, 50), [(50, 60 - 1e-3, 10), (50, 40 + 1e-3, 10)])
    one = route((10, 50), (90, 50), [(50, 60, 10)])
    assert hair.length > one.length * 0.99 and hair.length > 80.5
    assert np.all(np.abs(hair.polyline[:, 1] - 50) < 51)


def test_bounds_close_the_short_way():
    r = route((10, 60), (90, 60), [(50, 58, 15.5)], bounds=(0, 100, 0, 70))
    assert r.polyline[:, 1].max() <= 70 + 1e-9
    assert r.polyline[:, 1].min() < 58 - 15.5 + 1e-6
    free = route((10, 60), (90, 60), [(50, 58, 15.5)], bounds=(0, 100, 0, 100))
    assert free.polyline[:, 1].max() > 70 and free.length < r.length


def test_a_sealed_goal_has_no_route():
    ring = [(70 + 12 * np.cos(a), 50 + 12 * np.sin(a), 3.5)
            for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)]
    assert route((10, 50), (70, 50), ring) is None


def test_wall_with_a_door_goes_through_the_door():
    wall = [(x, 50, 4) for x in range(0, 80, 5)] + [(x, 50, 4) for x in range(90, 101, 5)]
    r = route((40, 10), (40, 90), wall)
    crossing = r.polyline[np.argmin(np.abs(r.polyline[:, 1] - 50))]
    assert 79 - 0.01 <= crossing[0] <= 86  # the rim of the last disc, sampled


def test_lazy_route_equals_the_full_one_among_fewer_discs():
    from planner.maps import Map
    from planner.shortest import blocking, lazy_shortest_route
    from tests.hard_maps import clutter, sealed

    for m_dict in (clutter(40, 1), sealed()):
        local = Map.from_dict(m_dict).normalized()
        discs = local.inflated
        full = shortest_route(local.start, local.goal, discs, local.bounds)
        lazy = lazy_shortest_route(local.start, local.goal, discs, local.bounds,
                                   blocking(local.start, local.goal, discs), len(discs))
        assert lazy.complete
        if full is None:
            assert lazy.route is None
        else:
            assert lazy.route.length == pytest.approx(full.length, rel=1e-12)
    few = lazy_shortest_route(local.start, local.goal, discs, local.bounds,
                              blocking(local.start, local.goal, discs), 2)
    assert not few.complete and few.route is None


def test_the_lazy_search_leaves_out_what_its_route_never_meets():
    from planner.shortest import blocking, lazy_shortest_route

    rng = np.random.default_rng(3)
    # One disc across the line, 150 in a far corner.
    far = np.column_stack([rng.uniform(80, 98, (150, 2)), np.full(150, 0.5)])
    discs = np.concatenate([[[50.0, 50.0, 5.0]], far])
    start, goal = np.array([10.0, 50.0]), np.array([90.0, 50.0])
    full = shortest_route(start, goal, discs, FIELD)
    lazy = lazy_shortest_route(start, goal, discs, FIELD, blocking(start, goal, discs),
                               len(discs))
    assert lazy.complete and lazy.route.length == pytest.approx(full.length, rel=1e-12)
    assert lazy.considered.sum() < 10


def test_circles_no_tangent_reaches_give_no_arcs_and_no_crash():
    # Every tangent point of the one circle lies inside the wall beside it: no arc at all.
    capsules = np.array([[40.0, 0.0, 40.0, 100.0, 5.0], [50.0, 50.0, 50.0, 50.0, 1.0]])
    r = shortest_route(np.array([10.0, 50.0]), np.array([90.0, 50.0]),
                       np.array([[50.0, 50.0, 1.0]]), FIELD, capsules=capsules)
    assert r is None


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 60), st.floats(0.0, 4.0), st.integers(0, 2**32 - 1))
def test_shortest_chain_is_scipys_dijkstra(nodes, density, seed):
    """scipy's csgraph is the oracle for the length; the chain must be a real path of that
    length. Parallel edges, zero weights and unreachable parts included."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    rng = np.random.default_rng(seed)
    edges = int(density * nodes)
    rows, cols = rng.integers(nodes, size=edges), rng.integers(nodes, size=edges)
    keep = rows != cols
    rows, cols = rows[keep], cols[keep]
    weights = np.where(rng.random(len(rows)) < 0.1, 0.0, rng.uniform(0.1, 5.0, len(rows)))
    target = int(rng.integers(nodes))
    found = shortest_chain(rows, cols, weights, nodes, 0, target)
    lightest = {}
    for u, v, w in zip(rows, cols, weights, strict=True):
        key = (min(u, v), max(u, v))
        lightest[key] = min(w, lightest.get(key, np.inf))
    pairs = np.array(list(lightest), dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((list(lightest.values()), (pairs[:, 0], pairs[:, 1])),
                       shape=(nodes, nodes)).tocsr()
    expected = dijkstra(graph, directed=False, indices=0)[target]
    if not np.isfinite(expected):
        assert found is None
        return
    length, chain = found
    assert length == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert chain[0] == 0 and chain[-1] == target
    steps = zip(chain[:-1], chain[1:], strict=True)
    walked = sum(lightest[(min(a, b), max(a, b))] for a, b in steps)
    assert walked == pytest.approx(length, rel=1e-12, abs=1e-12)


def test_pair_tangents_past_its_buffer_are_the_same_rows(monkeypatch):
    """More tangents kept than the one-pass buffer holds: counted, then filled again, the
    same rows in the same order."""
    from planner import kernels

    rng = np.random.default_rng(4)
    circles = np.column_stack([rng.uniform(0, 1, (30, 2)), rng.uniform(0.001, 0.02, 30)])
    owners = np.full((30, 1), -1)
    capsules = np.column_stack([circles[:, :2], circles[:, :2], circles[:, 2]])
    args = (circles, owners, capsules, (0.0, 1.0, 0.0, 1.0), 1e-9)
    whole = kernels.pair_tangents(*args)
    assert len(whole[0]) > 1000
    monkeypatch.setattr(kernels, "MAX_TANGENT_ROWS", 100)
    for got, want in zip(kernels.pair_tangents(*args), whole, strict=True):
        np.testing.assert_array_equal(got, want)


def test_an_office_grid_with_stray_cells_gets_its_exact_route():
    """tests/bench/bench_maps.py's 1000 x 1000-cell office with 0.2 % of the cells occupied
    at random: the exact route needs 863 corner circles, past the old cap of 400 (then
    ``skipped``); within the default cap it is exact, and the plan's path no shorter."""
    from planner import plan
    from tests.bench.bench_maps import office

    result = plan(office(np.random.default_rng(1), 0.002), {"seed": 0})
    assert result.optimality.status == "exact"
    assert result.feasible and 1.0 <= result.optimality.length_ratio < 1.01


@pytest.mark.parametrize("name", ["noisy-grid", "racks", "office"])
def test_tangents_kept_between_rounds_are_the_ones_computed_anew(name):
    """The lazy search's tangents, carried from round to round as capsules join (corners
    gaining their second edge among them), are each round's full computation, row for row."""
    from planner.maps import Map
    from planner.scene import build_scene
    from planner.shortest import TOL, _adjacency, _Tangents, clear_pairs
    from planner.spatial import build_index
    from tests.generated_maps import generate

    local = Map.from_dict(generate(name, 0)).normalized()
    scene = build_scene(local)
    order = np.random.default_rng(0).permutation(len(scene.capsules))
    tangents, considered = _Tangents(), np.zeros(len(scene.capsules), bool)
    for count in np.linspace(len(order) // 8, len(order), 5).astype(int):
        considered[order[:count]] = True
        nodes = np.unique(scene.ends[considered].ravel())
        adjacent = _adjacency(scene.ends[considered], nodes)
        capsules = scene.capsules[considered]
        index = build_index(capsules, local.bounds, 0.0)
        got = tangents.update(nodes, adjacent, considered, scene, index, local.bounds, TOL)
        want = clear_pairs(scene.circles[nodes], adjacent, capsules, index, local.bounds, TOL)
        assert len(want[0]) > 10
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


def test_shortest_chain_grows_its_heap_when_every_node_settled_improves_the_rest():
    """Each node settled shortens the way to every node after it, so the heap holds a stale
    entry per improvement, far more than it starts with (a slot per node): the answer is
    still scipy's."""
    from scipy.sparse.csgraph import dijkstra

    n = 60
    i, j = np.triu_indices(n, 1)
    # From 0 every node costs 1000 + 100 k; through node i, 100 (j - i) - 1 more: each
    # node settled takes one off every later node's distance.
    weights = np.where(i == 0, 1000.0 + 100.0 * j, 100.0 * (j - i) - 1.0)
    graph = np.zeros((n, n))
    graph[i, j] = weights
    length, chain = shortest_chain(i, j, weights, n, 0, n - 1)
    assert length == dijkstra(graph, directed=False, indices=0)[n - 1]
    assert chain == list(range(n))


def _raster_edges(blocked: np.ndarray, cols: int, size: float):
    """The edge list grid_route built before raster_chain, the oracle: the moves right, up,
    up-right and down-right of every cell, both ends free, a direction at a time."""
    ids = np.arange(len(blocked))
    rows = len(blocked) // cols
    gx, gy = ids % cols, ids // cols
    us, vs, ws = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ok = (gx + dx >= 0) & (gx + dx < cols) & (gy + dy >= 0) & (gy + dy < rows)
        u = ids[ok]
        v = u + dy * cols + dx
        keep = ~blocked[u] & ~blocked[v]
        us.append(u[keep])
        vs.append(v[keep])
        ws.append(np.full(keep.sum(), np.hypot(dx, dy) * size))
    return np.concatenate(us), np.concatenate(vs), np.concatenate(ws)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.floats(0.0, 0.6), st.integers(0, 2**32 - 1))
def test_a_raster_chain_is_the_chain_of_its_edge_list_to_the_bit(cols, rows, density, seed):
    """raster_chain finds its edges as it goes, in the order of the list it replaced: the
    same length and the same cells as shortest_chain on that list, ties and all, and None
    where no way through exists."""
    rng = np.random.default_rng(seed)
    blocked = rng.random(cols * rows) < density
    source, target = (int(v) for v in rng.integers(cols * rows, size=2))
    blocked[[source, target]] = False
    size = float(rng.uniform(1e-3, 2.0))
    found = raster_chain(blocked, cols, size, source, target)
    assert found == shortest_chain(*_raster_edges(blocked, cols, size), cols * rows, source,
                                   target)


def test_a_raster_chain_on_an_open_field_is_octile():
    """Without obstacles the chain's length is the octile distance: diagonal moves, then
    straight ones."""
    cols, rows, size = 300, 200, 0.5
    length, chain = raster_chain(np.zeros(cols * rows, bool), cols, size, 0,
                                 (rows - 1) * cols + cols - 1)
    assert length == pytest.approx(size * ((rows - 1) * np.sqrt(2) + (cols - rows)), rel=1e-12)
    assert chain[0] == 0 and len(chain) == cols


def test_the_grid_routes_raster_is_numpys_nearest_point_test():
    """guidance._rasterise (each capsule's cells in one compiled pass) blocks the cells whose
    centre is nearer than grow to a segment, to the bit of the numpy test it replaced over
    every (cell, capsule) pair; discs (segments of no length) too."""
    from planner.guidance import _rasterise
    from planner.scene import nearest_points

    rng = np.random.default_rng(7)
    a = rng.uniform(-1.0, 11.0, (60, 2))
    b = np.where(rng.random((60, 1)) < 0.3, a, a + rng.normal(0.0, 2.0, (60, 2)))
    capsules = np.column_stack([a, b, rng.uniform(0.0, 1.0, 60)])
    cols, rows, size, x_min, y_min = 31, 27, 0.37, -0.5, 0.3
    grow = capsules[:, 4] + 0.25 * size
    low, high = np.minimum(a, b), np.maximum(a, b)
    lo = np.floor((low - grow[:, None] - [x_min, y_min]) / size).astype(np.int64)
    hi = np.floor((high + grow[:, None] - [x_min, y_min]) / size).astype(np.int64)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, [cols - 1, rows - 1])
    blocked = np.zeros(cols * rows, bool)
    _rasterise(capsules, lo, hi, x_min, y_min, size, grow, cols, blocked)
    ix, iy = np.meshgrid(np.arange(cols), np.arange(rows))
    centres = np.column_stack([x_min + (ix.ravel() + 0.5) * size,
                               y_min + (iy.ravel() + 0.5) * size])
    expected = np.zeros(cols * rows, bool)
    for capsule, g in zip(capsules, grow, strict=True):
        pieces = np.repeat(capsule[None], len(centres), axis=0)
        expected |= np.linalg.norm(centres - nearest_points(centres, pieces), axis=1) < g
    assert 0 < blocked.sum() < len(blocked)
    assert np.array_equal(blocked, expected)
