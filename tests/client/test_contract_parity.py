"""The client's models against the server's OpenAPI: a field added on one side and not on
the other fails here, not in a fleet's code."""

from __future__ import annotations

from dataclasses import fields

import pytest
from planner_client import cli, models
from planner_client.client import request_body

from service.app import create_app

# Client model -> the server's schema of the same JSON object.
COUNTERPARTS = {
    models.Map: "MapModel",
    models.PathMetrics: "PathMetrics",
    models.Violation: "Violation",
    models.Timing: "Timing",
    models.Optimality: "Optimality",
    models.Scene: "Scene",
    models.PlanResult: "PlanResult",
    models.ProgressEvent: "ProgressEvent",
    models.Job: "Job",
}
CLIENT_ONLY = {"raw"}  # the answer's JSON as it came, kept beside the typed view


@pytest.fixture(scope="module")
def schemas() -> dict:
    return create_app().openapi()["components"]["schemas"]


def enum_of(schemas: dict, schema: dict) -> set[str]:
    """The values a (possibly referenced, possibly nullable) enum property takes."""
    for option in [schema, *schema.get("anyOf", [])]:
        if "$ref" in option:
            option = schemas[option["$ref"].rsplit("/", 1)[1]]
        if "enum" in option:
            return set(option["enum"])
    raise AssertionError(f"no enum in {schema}")


@pytest.mark.parametrize("model", COUNTERPARTS, ids=lambda m: m.__name__)
def test_each_client_model_has_the_servers_fields_exactly(schemas, model):
    server = set(schemas[COUNTERPARTS[model]]["properties"])
    client = {f.name for f in fields(model)} - CLIENT_ONLY
    assert client - server == set(), "fields the server does not send"
    assert server - client == set(), "fields the client drops"


def test_the_request_the_client_builds_is_the_servers_plan_request(schemas):
    body = request_body({"start": [0, 0], "goal": [1, 1]}, algorithm="gwo", search="route",
                        settings={"population": 10}, progress_path=True)
    assert set(body) == set(schemas["PlanRequest"]["properties"])


def test_the_cli_offers_every_algorithm_and_search_the_server_takes(schemas):
    request = schemas["PlanRequest"]["properties"]
    assert set(cli.ALGORITHMS) == enum_of(schemas, request["algorithm"])
    assert set(cli.SEARCHES) == enum_of(schemas, request["search"])
