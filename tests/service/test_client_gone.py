"""ClientGone: a client leaving mid-answer ends quietly; every other fault still surfaces."""

import asyncio

import anyio
import pytest

from service.middleware import ClientGone


def app_raising(exc: BaseException, started: bool):
    async def app(scope, receive, send):
        if started:
            await send({"type": "http.response.start", "status": 200, "headers": []})
        raise exc

    return app


def run(app) -> None:
    async def send(message):
        pass

    async def receive():
        return {"type": "http.disconnect"}

    asyncio.run(ClientGone(app)({"type": "http", "path": "/x"}, receive, send))


@pytest.mark.parametrize("exc", [anyio.BrokenResourceError(), anyio.ClosedResourceError(),
                                 ExceptionGroup("keep-alive", [anyio.BrokenResourceError()])])
def test_a_client_gone_after_the_answer_started_is_not_an_error(exc):
    run(app_raising(exc, started=True))


@pytest.mark.parametrize("exc, started", [
    (anyio.BrokenResourceError(), False),  # before the answer: a fault of ours
    (ValueError("boom"), True),
    (ExceptionGroup("mixed", [anyio.BrokenResourceError(), ValueError("boom")]), True),
])
def test_other_faults_surface_unchanged(exc, started):
    with pytest.raises(type(exc)) as raised:
        run(app_raising(exc, started))
    assert raised.value is exc
