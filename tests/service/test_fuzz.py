"""Whatever a client sends, the answer is a 2xx or a 4xx problem, never a 5xx."""

from __future__ import annotations

import copy
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.maps import field_map

pytestmark = pytest.mark.anyio

VALID = {"map": field_map([(50, 50, 10)]), "algorithm": "gwo", "search": "1d",
         "settings": {"population": 8, "iterations": 5, "nodes": 3, "seed": 1}}
LEAVES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**20, 10**20),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(-1e3, 1e3), max_size=3), st.dictionaries(st.text(max_size=4),
                                                               st.integers(), max_size=2))


def paths(value, prefix=()):
    """Every key path into a nested JSON value."""
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from paths(v, (*prefix, i))


# The same with a pose, so that its fields are mutated too.
POSED = {**VALID, "map": {**VALID["map"], "start_heading": 0.5, "goal_heading": -1.0,
                          "min_turning_radius": 3.0}}


@st.composite
def mutated(draw, base: dict = VALID):
    body = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from([p for p in paths(base) if p]))
        node = body
        try:
            for key in path[:-1]:
                node = node[key]
            if draw(st.booleans()) and isinstance(node, dict):
                node.pop(path[-1], None)
            else:
                node[path[-1]] = draw(LEAVES)
        except (KeyError, IndexError, TypeError):
            continue
    return body


FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


async def never_a_5xx(client, body: dict) -> None:
    text = json.dumps(body, allow_nan=True)
    for route in ("/v1/plan", "/v1/jobs"):
        r = await client.post(route, content=text, headers={"content-type": "application/json"})
        assert r.status_code < 500, (route, r.status_code, r.text, text)
        if r.status_code >= 400:
            problem = r.json()
            assert problem["code"] and problem["detail"]
        elif route == "/v1/jobs":
            await client.delete(f"/v1/jobs/{r.json()['id']}")


@FUZZ
@given(body=mutated())
async def test_mutated_requests_never_get_a_5xx(client, body):
    await never_a_5xx(client, body)


@FUZZ
@given(body=mutated(POSED))
async def test_mutated_posed_requests_never_get_a_5xx(client, body):
    await never_a_5xx(client, body)


@FUZZ
@given(body=mutated())
async def test_mutated_requests_never_get_a_5xx_in_shared_mode(shared_client, body):
    await never_a_5xx(shared_client, body)
