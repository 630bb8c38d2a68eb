"""Shared fixtures: maps, and real uvicorn servers on loopback ports."""

from collections.abc import Iterator

import pytest

from planner.runtime import tune_allocator
from tests.maps import CASE1_OBSTACLES, field_map
from tests.servers import LiveServer, start_server, stop_server

tune_allocator()


@pytest.fixture
def case1_map() -> dict:
    """The paper's case 1 end points with three discs around the straight line."""
    return field_map(CASE1_OBSTACLES)


@pytest.fixture(scope="session")
def live() -> Iterator[LiveServer]:
    """A real uvicorn on a loopback port with two workers, shared by the stream tests."""
    server = start_server(PLANNER_WORKERS="2", PLANNER_PROGRESS_INTERVAL_S="0.02")
    yield server
    stop_server(server)


@pytest.fixture
def lone_server() -> Iterator[LiveServer]:
    """A one-worker server of a test's own, for tests that kill workers or shut it down."""
    server = start_server(PLANNER_WORKERS="1", PLANNER_SHUTDOWN_GRACE_S="3")
    yield server
    stop_server(server)
