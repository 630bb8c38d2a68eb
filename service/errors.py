"""The handlers that turn every failure, the framework's included, into a problem document
answer (service.problems holds the documents themselves)."""

from __future__ import annotations

import logging
from collections.abc import Sequence

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from service.problems import MAX_MSG, ServiceError, problem, store_unavailable
from service.schemas import OBSTACLE_TAGS, FieldError, PlanRequest, ProblemDetails
from service.store import StoreUnavailable

PROBLEM_JSON = "application/problem+json"
INTERNAL_DETAIL = "unexpected server error"
HTTP_CODES = {400: "BAD_REQUEST", 404: "NOT_FOUND", 405: "METHOD_NOT_ALLOWED",
              408: "REQUEST_TIMEOUT", 413: "PAYLOAD_TOO_LARGE", 415: "UNSUPPORTED_MEDIA_TYPE"}
log = logging.getLogger("service")
# The request's own fields that a client may send inside ``settings`` by mistake.
_BESIDE_SETTINGS = frozenset(PlanRequest.model_fields) - {"map", "settings"}


def problem_response(problem: ProblemDetails,
                     headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(problem.model_dump(exclude_none=True), status_code=problem.status,
                        media_type=PROBLEM_JSON, headers=headers)


def _obstacle_kind(loc: Sequence) -> str | None:
    """The union tag in an obstacle's location (body.map.obstacles.3.polygon.points)."""
    if (tuple(loc[:3]) == ("body", "map", "obstacles") and len(loc) > 4
            and isinstance(loc[3], int) and loc[4] in OBSTACLE_TAGS):
        return loc[4]
    return None


def _field_error(e: dict) -> FieldError:
    loc = list(e["loc"])
    if _obstacle_kind(loc):
        del loc[4]  # the client wrote obstacles[3].points, not obstacles[3].polygon.points
    loc = [p if isinstance(p, int) else str(p)[:MAX_MSG] for p in loc]
    msg = str(e["msg"])
    if (e["type"] == "extra_forbidden" and loc[:2] == ["body", "settings"] and len(loc) == 3
            and loc[2] in _BESIDE_SETTINGS):
        msg += f"; {loc[2]} is a field of the request itself, beside map and settings"
    return FieldError(loc=loc, msg=msg[:MAX_MSG], type=str(e["type"])[:MAX_MSG])


def invalid_request(raw: Sequence[dict], cap: int) -> ProblemDetails:
    """A 400/422 listing the first ``cap`` field errors: a body of a million bad fields
    gets an answer of bounded size."""
    errors = [_field_error(e) for e in raw[:cap]]
    status, code = _validation_code(raw[:cap], errors)
    where = "; ".join(f"{'.'.join(map(str, e.loc))}: {e.msg}" for e in errors[:5])
    if len(raw) > cap:
        where += f" (and {len(raw) - cap:,} more errors; the first {cap} are listed)"
    return ProblemDetails(title="Invalid request", status=status, detail=where, code=code,
                          errors=errors)


def _validation_code(raw: Sequence[dict], errors: list[FieldError]) -> tuple[int, str]:
    if any(e.type == "json_invalid" for e in errors):
        return 400, "INVALID_JSON"
    if any(e.loc[1:2] in (["algorithm"], ["search"]) for e in errors):
        return 422, "INVALID_PLANNER"
    if any(e.loc[1:3] == ["map", "grid"] for e in errors):
        return 422, "INVALID_GRID"
    # A polygon's faults and an obstacle of no known type; a disc's stay INVALID_REQUEST
    # as they were before polygons.
    if any(_obstacle_kind(e["loc"]) == "polygon" or e["type"] == "obstacle_type" for e in raw):
        return 422, "INVALID_OBSTACLE"
    return 422, "INVALID_REQUEST"


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(StoreUnavailable)
    async def _store(_: Request, exc: StoreUnavailable) -> JSONResponse:
        error = store_unavailable(exc)
        return problem_response(error.problem, error.headers)

    @app.exception_handler(ServiceError)
    async def _service(_: Request, exc: ServiceError) -> JSONResponse:
        if exc.problem.code == "INTERNAL":
            # The worker's exception text is for the log, not for the client.
            log.error("internal error: %s", exc.problem.detail)
            return problem_response(problem(500, "INTERNAL", INTERNAL_DETAIL), exc.headers)
        return problem_response(exc.problem, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return problem_response(invalid_request(exc.errors(),
                                                request.app.state.settings.limits.max_validation_errors))

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = HTTP_CODES.get(exc.status_code, "HTTP_ERROR")
        return problem_response(problem(exc.status_code, code, str(exc.detail)[:MAX_MSG]),
                                getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _unexpected(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return problem_response(ProblemDetails(title="Internal error", status=500,
                                               detail=INTERNAL_DETAIL, code="INTERNAL"))
