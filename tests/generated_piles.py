"""Seeded maps whose discs pile on each other: the request's size is fixed, the overlap is not.

A fleet's map turned into discs (one per occupied cell, or per lidar return) overlaps
itself everywhere; these classes are that, and its extremes. ``pile(name, count, seed)``
draws ``count`` discs of class ``name`` on a 100 x 100 field, start (5, 5) and goal (95, 95)
unless the class says otherwise, robot radius 0.5.
"""

from __future__ import annotations

import numpy as np

from tests.maps import field_map


def _block(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """All discs in one 20 x 20 block in the middle, overlapping one another."""
    return rng.uniform(40, 60, (count, 2)), rng.uniform(0.3, 1.0, count)


def _identical(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """One disc, ``count`` times."""
    centre = rng.uniform(35, 65, 2)
    return np.tile(centre, (count, 1)), np.full(count, rng.uniform(3, 10))


def _nested(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Discs one inside the next (each centre within the gap of radii of the next)."""
    radii = np.linspace(0.5, rng.uniform(10, 25), count)
    angle = rng.uniform(0, 2 * np.pi, count - 1)
    step = 0.9 * np.diff(radii) * rng.uniform(0, 1, count - 1)
    moves = step[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    offsets = np.concatenate([np.cumsum(moves[::-1], axis=0)[::-1], np.zeros((1, 2))])
    return 50 + offsets, radii


def _cells(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """An occupancy grid's walls as discs: one of radius 0.75 cell per occupied cell, so
    that neighbours overlap; rooms walled as thick as ``count`` cells make them, and a
    door into every room."""
    side, first, spacing = 160, 20, 35
    walls = len(range(first, side, spacing))
    thick = max(1, int(np.ceil(count / (2 * walls * side))))
    occupied = np.zeros((side, side), bool)
    for k in range(first, side, spacing):
        occupied[k:k + thick, :] = occupied[:, k:k + thick] = True
    # A door in every stretch of wall between two crossing walls, so every room has one.
    edges = [0, *range(first, side, spacing), side]
    for k in range(first, side, spacing):
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            door = int(rng.integers(lo + thick + 4, max(lo + thick + 5, hi - 4)))
            occupied[k:k + thick, door - 4:door + 4] = False
            occupied[door - 4:door + 4, k:k + thick] = False
    rows, cols = np.nonzero(occupied)
    order = rng.permutation(len(rows))[:count]
    cell = 100 / side
    centres = np.column_stack([cols[order], rows[order]]) * cell + 0.5 * cell
    return centres, np.full(len(centres), 0.75 * cell)


def _huge(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Discs tens of times the map's size, centred far outside, each reaching 15-30 of
    the centre: the free space is what the deepest of them leave."""
    angle, distance = rng.uniform(0, 2 * np.pi, count), rng.uniform(300, 3000, count)
    centres = 50 + distance[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    return centres, distance - rng.uniform(15, 30, count)


CLASSES = {"block": _block, "identical": _identical, "nested": _nested, "cells": _cells,
           "huge": _huge}
# Ends inside the free space each class leaves.
_ENDS = {"huge": ((40.0, 50.0), (60.0, 50.0))}


def pile(name: str, count: int, seed: int = 0) -> dict:
    """Map of class ``name`` with ``count`` discs, in the contract's JSON shape."""
    start, goal = _ENDS.get(name, ((5.0, 5.0), (95.0, 95.0)))
    centres, radii = CLASSES[name](np.random.default_rng(seed), count)
    keep = ((np.hypot(*(centres - start).T) > radii + 0.6)
            & (np.hypot(*(centres - goal).T) > radii + 0.6))
    discs = [(float(x), float(y), float(r)) for (x, y), r in zip(centres[keep], radii[keep],
                                                                 strict=True)]
    return field_map(discs, start=start, goal=goal, robot_radius=0.5)
