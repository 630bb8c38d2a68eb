"""The grouped settings: their environment names, the comma lists, and the 0.2.0 names refused."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from pydantic import ValidationError

from service.settings import AccessSettings, JobSettings, ServiceSettings, moved_variables


@pytest.fixture
def env(monkeypatch) -> pytest.MonkeyPatch:
    """The environment with no PLANNER_* variable of the runner's own."""
    for name in [n for n in os.environ if n.startswith("PLANNER_")]:
        monkeypatch.delenv(name)
    return monkeypatch


def test_a_group_s_variable_has_the_group_and_two_underscores(env):
    env.setenv("PLANNER_WORKERS", "3")
    env.setenv("PLANNER_JOBS__MAX_QUEUE", "7")
    env.setenv("PLANNER_SHARED__REDIS_PREFIX", "fleet")
    s = ServiceSettings()
    assert (s.workers, s.jobs.max_queue, s.shared.redis_prefix) == (3, 7, "fleet")
    assert s.jobs.queue_share == JobSettings().queue_share  # the rest keep their defaults


def test_the_environment_and_the_call_merge_field_by_field(env):
    env.setenv("PLANNER_JOBS__MAX_QUEUE", "7")
    s = ServiceSettings(workers=1, jobs={"queue_share": 1.0})
    assert (s.jobs.max_queue, s.jobs.queue_share) == (7, 1.0)
    assert ServiceSettings(workers=1, jobs=JobSettings(max_queue=2)).jobs.max_queue == 2


def test_lists_are_comma_separated_in_the_environment_and_lists_in_python(env):
    env.setenv("PLANNER_ACCESS__API_KEYS", "alice:k1, bob:k2,")
    env.setenv("PLANNER_ACCESS__TRUSTED_HOSTS", "planner, *.fleet.example")
    s = ServiceSettings(workers=1)
    assert s.access.api_keys == ["alice:k1", "bob:k2"]
    assert s.access.trusted_hosts == ["planner", "*.fleet.example"]
    assert s.access.cors_origins == []
    given = AccessSettings(cors_origins=["https://a.example", " https://b.example "])
    assert given.cors_origins == ["https://a.example", "https://b.example"]
    assert AccessSettings(cors_origins="https://a.example").cors_origins == ["https://a.example"]
    assert "k1" not in repr(s)  # the keys stay out of logs


def test_a_misspelt_or_flat_setting_is_an_error_not_a_default(env):
    with pytest.raises(ValidationError, match="max_queu"):
        ServiceSettings(workers=1, jobs={"max_queu": 2})
    with pytest.raises(ValidationError, match="max_queue"):
        ServiceSettings(workers=1, max_queue=2)  # the 0.2.0 form
    with pytest.raises(ValidationError, match="max_obstacles"):
        ServiceSettings(workers=1, jobs={"max_obstacles": 5})  # a field of another group
    env.setenv("PLANNER_JOBS__MAX_QUEU", "2")
    with pytest.raises(ValidationError, match="max_queu"):
        ServiceSettings(workers=1)


def test_a_pure_api_replica_still_needs_redis(env):
    with pytest.raises(ValidationError, match="PLANNER_REDIS_URL"):
        ServiceSettings(workers=0)
    assert ServiceSettings(workers=0, redis_url="redis://127.0.0.1:6379/0").workers == 0


def test_the_names_before_0_3_0_are_found_with_their_new_ones():
    found = moved_variables({"PLANNER_MAX_QUEUE": "2", "PLANNER_API_KEYS": "a:b",
                             "PLANNER_WORKERS": "1", "PLANNER_API_KEY": "client's own"})
    assert found == ["PLANNER_MAX_QUEUE is now PLANNER_JOBS__MAX_QUEUE",
                     "PLANNER_API_KEYS is now PLANNER_ACCESS__API_KEYS"]


@pytest.mark.parametrize("module", ["service", "service.worker"])
def test_the_service_refuses_a_variable_by_its_old_name(module):
    env = {**{k: v for k, v in os.environ.items() if not k.startswith("PLANNER_")},
           "PLANNER_WORKERS": "1", "PLANNER_MAX_QUEUE": "2"}
    done = subprocess.run([sys.executable, "-m", module], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode != 0
    assert "PLANNER_MAX_QUEUE is now PLANNER_JOBS__MAX_QUEUE" in done.stderr


@pytest.mark.parametrize("pattern", ["a*.example.org", "*", "*.", "planner.*"])
def test_a_trusted_host_pattern_starlette_would_refuse_is_a_settings_error(pattern):
    with pytest.raises(ValidationError, match="host name"):
        ServiceSettings(access={"trusted_hosts": ["planner", pattern]})
    assert ServiceSettings(access={"trusted_hosts": "planner, *.fleet.example"}
                           ).access.trusted_hosts == ["planner", "*.fleet.example"]
