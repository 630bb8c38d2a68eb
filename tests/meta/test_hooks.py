"""The suite's own hooks: skips fail under PLANNER_REQUIRE_ALL=1, broken log calls fail a test."""

from pathlib import Path

import pytest

pytest_plugins = ["pytester"]
ROOT = str(Path(__file__).resolve().parents[2])


@pytest.fixture(autouse=True)
def importable_tests(monkeypatch):
    """The inner runs are subprocesses (apart from this run's own log capture) that import
    the hooks from this checkout."""
    monkeypatch.setenv("PYTHONPATH", ROOT)

CONFTEST = "from tests.conftest import fail_on_logging_errors, pytest_runtest_makereport\n"
SKIPPING = """
import pytest

def test_needs_redis():
    pytest.skip("no Redis at 127.0.0.1:6379")
"""


def test_a_skip_fails_when_every_part_is_required(pytester, monkeypatch):
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(SKIPPING)
    monkeypatch.setenv("PLANNER_REQUIRE_ALL", "1")
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*PLANNER_REQUIRE_ALL=1*no Redis at 127.0.0.1:6379*"])


def test_a_skip_stays_a_skip_otherwise(pytester, monkeypatch):
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(SKIPPING)
    monkeypatch.delenv("PLANNER_REQUIRE_ALL", raising=False)
    pytester.runpytest_subprocess("-rs").assert_outcomes(skipped=1)


def test_a_broken_log_call_at_info_fails_the_test(pytester):
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile("""
import logging

def test_logs_a_job():
    logging.getLogger("service.jobs").info("nodes=%d", "auto")

def test_logs_well():
    logging.getLogger("service.jobs").info("nodes=%s", "auto")
""")
    # Without pytest's own log capture (which raises at the call), the hook still catches it.
    result = pytester.runpytest_subprocess("-p", "no:logging")
    result.assert_outcomes(passed=2, errors=1)
    result.stdout.fnmatch_lines(["logging errors:", "*'nodes=%d'*TypeError*"])
