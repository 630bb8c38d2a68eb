"""Occupancy grids: decoding as ROS does, and the traced edges against a brute-force cell test."""

import base64

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.errors import MapError
from planner.grids import OccupancyGrid, trace


def grid_dict(cells: np.ndarray, **extra) -> dict:
    h, w = cells.shape
    return {"resolution": 0.5, "origin": [1.0, 2.0], "width": w, "height": h,
            "data": cells.ravel().tolist(), **extra}


def test_list_and_base64_data_decode_alike_with_row_zero_at_the_bottom():
    cells = np.array([[0, 100, -1], [50, 65, 0]], np.int8)
    as_list = OccupancyGrid.from_dict(grid_dict(cells))
    as_b64 = OccupancyGrid.from_dict({**grid_dict(cells),
                                      "data": base64.b64encode(cells.tobytes()).decode()})
    assert np.array_equal(as_list.cells, as_b64.cells)
    assert as_list.cells[0, 1] == 100  # row 0 is the first W values: the bottom row
    assert as_list.extent == (1.0, 2.5, 2.0, 3.0)
    assert as_list.occupied.tolist() == [[False, True, True], [False, True, False]]
    free_unknown = OccupancyGrid.from_dict(grid_dict(cells, unknown="free", occupied_thresh=50))
    assert free_unknown.occupied.tolist() == [[False, True, False], [True, True, False]]


@pytest.mark.parametrize("change, field", [
    ({"data": [0, 0, 0]}, "data"),
    ({"data": [0, 0, 0, 101]}, "data"),
    ({"data": [0, 0, 0, -2]}, "data"),
    ({"data": "not base64!"}, "data"),
    ({"data": base64.b64encode(bytes([0, 0, 0])).decode()}, "data"),
    ({"data": [0.5, 0, 0, 0]}, "data"),
    ({"resolution": 0}, "resolution"),
    ({"resolution": float("nan")}, "resolution"),
    ({"origin": [float("inf"), 0]}, "origin"),
    ({"width": 0}, "width"),
    ({"unknown": "maybe"}, "unknown"),
    ({"occupied_thresh": 101}, "occupied_thresh"),
])
def test_bad_grids_are_invalid_grid_naming_the_field(change, field):
    with pytest.raises(MapError) as err:
        OccupancyGrid.from_dict({**grid_dict(np.zeros((2, 2), np.int8)), **change})
    assert err.value.code == "INVALID_GRID"
    assert err.value.location == ("grid", field)


def brute_force_boundary(occupied: np.ndarray) -> set[tuple[int, int, int, int]]:
    """Every unit cell edge between an occupied cell and a free one (or the outside)."""
    h, w = occupied.shape

    def occ(i, j):
        return 0 <= i < h and 0 <= j < w and occupied[i, j]

    units = set()
    for i in range(h + 1):
        for j in range(w):
            if occ(i - 1, j) != occ(i, j):
                units.add((j, i, j + 1, i))
    for i in range(h):
        for j in range(w + 1):
            if occ(i, j - 1) != occ(i, j):
                units.add((j, i, j, i + 1))
    return units


def unit_pieces(edges: np.ndarray) -> list[tuple[int, int, int, int]]:
    pieces = []
    for x0, y0, x1, y1 in edges.tolist():
        if y0 == y1:
            pieces += [(x, y0, x + 1, y0) for x in range(min(x0, x1), max(x0, x1))]
        else:
            pieces += [(x0, y, x0, y + 1) for y in range(min(y0, y1), max(y0, y1))]
    return pieces


@settings(max_examples=200, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_traced_edges_are_exactly_the_cell_boundary_merged(occupied):
    tracing = trace(occupied)
    pieces = unit_pieces(tracing.edges)
    # Every boundary unit edge once, nothing else: the merge lost and doubled nothing.
    assert sorted(pieces) == sorted(brute_force_boundary(occupied))
    # Merged: no two edges on one line meet end to end.
    for horizontal in (True, False):
        axis = 1 if horizontal else 0
        mask = (tracing.edges[:, 1] == tracing.edges[:, 3]) == horizontal
        ends = {(tuple(e[2:]), e[axis]) for e in tracing.edges[mask]}
        starts = {(tuple(e[:2]), e[axis]) for e in tracing.edges[mask]}
        assert not ends & starts
    # Corners: convex where one of the four cells round it is occupied, reflex where three.
    padded = np.pad(occupied, 1)
    for (x, y), convex in zip(tracing.corners.tolist(), tracing.convex, strict=True):
        around = padded[y:y + 2, x:x + 2].sum()
        assert around in (1, 3)
        assert convex == (around == 1)


def test_diagonal_cells_share_no_corner_circle():
    occupied = np.array([[True, False], [False, True]])
    tracing = trace(occupied)
    # The runs pass through the shared corner (1, 1); it is no edge end.
    assert [1, 1] not in tracing.corners.tolist()
    assert len(tracing.edges) == 6
