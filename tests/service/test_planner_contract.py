"""The planner's typed result and settings against the service's JSON contract: a field on one
side and not the other, or a default written differently, fails here."""

import dataclasses
import typing

import pytest
from pydantic import BaseModel

import planner
from planner import PlanSettings, plan
from service.schemas import AlgorithmSettings, PlanRequest
from service.schemas import PlanResult as ResultSchema


def _inner(tp: object, kind: typing.Callable[[object], bool]) -> type | None:
    """The class ``kind`` accepts inside an annotation (``X | None``, ``tuple[X, ...]``)."""
    if isinstance(tp, type) and kind(tp):
        return tp
    for arg in typing.get_args(tp):
        found = _inner(arg, kind)
        if found is not None:
            return found
    return None


def dataclass_tree(cls: type) -> dict:
    hints = typing.get_type_hints(cls)
    return {f.name: (dataclass_tree(sub) if (sub := _inner(
        hints[f.name], dataclasses.is_dataclass)) else None) for f in dataclasses.fields(cls)}


def model_tree(model: type[BaseModel]) -> dict:
    def is_model(t: object) -> bool:
        return isinstance(t, type) and issubclass(t, BaseModel)

    return {name: (model_tree(sub) if (sub := _inner(field.annotation, is_model)) else None)
            for name, field in model.model_fields.items()}


def test_the_result_has_the_contract_s_fields_at_every_level():
    assert dataclass_tree(planner.PlanResult) == model_tree(ResultSchema)


@pytest.mark.parametrize("m", [
    {"bounds": {"x_min": 0, "x_max": 10, "y_min": 0, "y_max": 10}, "start": [1, 1],
     "goal": [9, 9], "obstacles": [{"x": 5, "y": 5, "r": 1.5}]},
    {"bounds": {"x_min": 0, "x_max": 10, "y_min": 0, "y_max": 10}, "start": [1, 1],
     "goal": [9, 9], "start_heading": 0.0, "min_turning_radius": 1.0,
     "obstacles": [{"type": "polygon", "points": [[4, 4], [6, 4], [5, 6]]}]},
], ids=["disc", "pose and polygon"])
def test_a_plan_s_plain_data_is_the_contract_s_result_unchanged(m):
    data = plan(m, {"population": 10, "iterations": 5, "seed": 3}).to_dict()
    assert ResultSchema.model_validate(data).model_dump(mode="json") == data


def test_plan_settings_are_the_request_s_settings_with_the_same_defaults():
    request = PlanRequest.model_validate({"map": {"start": [0, 0], "goal": [1, 1], "bounds": {
        "x_min": 0, "x_max": 1, "y_min": 0, "y_max": 1}}})
    contract = {**AlgorithmSettings().model_dump(), "algorithm": request.algorithm,
                "search": request.search}
    assert dataclasses.asdict(PlanSettings()) == contract
