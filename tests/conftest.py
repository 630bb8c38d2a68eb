"""Shared fixtures and hooks: maps, real uvicorn servers on loopback, strict skips and logging."""

import logging
import os
from collections.abc import Iterator

import pytest

from planner.runtime import prepare_process
from tests.maps import CASE1_OBSTACLES, field_map
from tests.servers import LiveServer, start_server, stop_server


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the kernels once, here, before any test starts a server: its worker processes
    then load them from numba's on-disk cache instead of compiling them side by side
    (tens of seconds on a fresh machine, past a live server's readiness wait)."""
    prepare_process()

# CI sets this so that a test skipped for a missing part (Redis, chromium, docker) fails.
REQUIRE_ALL = "PLANNER_REQUIRE_ALL"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    if (report.skipped and os.environ.get(REQUIRE_ALL) == "1"
            and not hasattr(report, "wasxfail")):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"skipped while {REQUIRE_ALL}=1: {reason}"


class LoggingErrors(logging.Handler):
    """Formats every record it sees and keeps those that could not be formatted."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.failures: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.format(record)
        except Exception as exc:  # what logging would print as "--- Logging error ---"
            self.failures.append(f"{record.name} {record.pathname}:{record.lineno} "
                                 f"{record.msg!r} % {record.args!r}: {exc!r}")


@pytest.fixture(autouse=True)
def fail_on_logging_errors() -> Iterator[None]:
    """Log the service and planner at INFO, and fail a test whose log calls are broken."""
    checker = LoggingErrors()
    root = logging.getLogger()
    loggers = [logging.getLogger(name) for name in ("service", "planner", "uvicorn")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.INFO)
    root.addHandler(checker)
    try:
        yield
    finally:
        root.removeHandler(checker)
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)
    if checker.failures:
        pytest.fail("logging errors:\n" + "\n".join(checker.failures), pytrace=False)


@pytest.fixture
def case1_map() -> dict:
    """The paper's case 1 end points with three discs around the straight line."""
    return field_map(CASE1_OBSTACLES)


@pytest.fixture(scope="session")
def live() -> Iterator[LiveServer]:
    """A real uvicorn on a loopback port with two workers, shared by the stream tests."""
    server = start_server(PLANNER_WORKERS="2", PLANNER_EVENTS__PROGRESS_INTERVAL_S="0.02")
    yield server
    stop_server(server)


@pytest.fixture
def lone_server() -> Iterator[LiveServer]:
    """A one-worker server of a test's own, for tests that kill workers or shut it down."""
    server = start_server(PLANNER_WORKERS="1", PLANNER_SHUTDOWN_GRACE_S="3")
    yield server
    stop_server(server)
