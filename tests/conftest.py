"""Shared fixtures for the planner and service tests."""

import pytest

from planner.runtime import tune_allocator
from tests.maps import CASE1_OBSTACLES, field_map

tune_allocator()


@pytest.fixture
def case1_map() -> dict:
    """The paper's case 1 end points with three discs around the straight line."""
    return field_map(CASE1_OBSTACLES)
