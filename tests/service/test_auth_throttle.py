"""The throttle of failed key checks: 429 past an address's budget, clients already known
at that address still served, other addresses untouched, a bounded table of addresses."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable

import httpx
import pytest

from service.app import create_app
from service.auth_throttle import FailureThrottle, source_of
from service.buckets import LocalBuckets
from service.settings import ServiceSettings
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip
from tests.servers import start_server, stop_server
from tests.service.conftest import API_KEYS, KEYS, wait_ready

pytestmark = pytest.mark.anyio
BUDGET = 3
WRONG = "wrong-key-0123456789abcdef"


@pytest.fixture(scope="module")
async def peer(anyio_backend) -> AsyncIterator[Callable[..., httpx.AsyncClient]]:
    """Clients of one keyed app as seen from a given address, with a key or none. Each
    test spends the budgets of addresses of its own."""
    app = create_app(ServiceSettings(workers=1, access={"api_keys": API_KEYS,
                                                        "auth_failure_budget": BUDGET,
                                                        "auth_failure_window_s": 600}))
    opened: list[httpx.AsyncClient] = []

    def make(host: str, key: str | None = None) -> httpx.AsyncClient:
        headers = {"Authorization": f"Bearer {key}"} if key else {}
        opened.append(httpx.AsyncClient(
            transport=httpx.ASGITransport(app=app, client=(host, 40000)),
            base_url="http://planner", headers=headers))
        return opened[-1]

    async with app.router.lifespan_context(app):
        await wait_ready(make("192.0.2.254"))
        yield make
    for c in opened:
        await c.aclose()


async def spend(c: httpx.AsyncClient) -> None:
    for _ in range(BUDGET):
        assert (await c.get("/v1/algorithms")).status_code == 401


async def test_an_address_past_its_budget_gets_429_and_no_more_checks(peer):
    wrong = peer("198.51.100.1", WRONG)
    await spend(wrong)
    r = await wrong.get("/v1/jobs")
    assert r.status_code == 429 and r.headers["content-type"] == "application/problem+json"
    assert r.json()["code"] == "AUTH_THROTTLED" and int(r.headers["retry-after"]) >= 1
    # The same wait to the millisecond, as every refusal that says when to retry.
    assert 0 < r.json()["retry_after"] <= int(r.headers["retry-after"])
    # No key, a spoofed X-Forwarded-For, even a right key never used from here: not
    # checked, so the address cannot go on guessing.
    assert (await peer("198.51.100.1").get("/v1/jobs")).status_code == 429
    assert (await wrong.get("/v1/jobs", headers={"X-Forwarded-For": "203.0.113.9"})
            ).status_code == 429
    assert (await peer("198.51.100.1", KEYS["bob"]).get("/v1/jobs")).status_code == 429
    assert (await wrong.get("/healthz")).status_code == 200  # probes stay open
    # Other addresses keep their own budgets.
    assert (await peer("198.51.100.2", WRONG).get("/v1/jobs")).status_code == 401
    assert (await peer("198.51.100.2", KEYS["bob"]).get("/v1/jobs")).status_code == 200


async def test_a_client_that_authenticated_from_the_address_is_not_locked_out(peer):
    alice = peer("198.51.100.3", KEYS["alice"])
    assert (await alice.get("/v1/jobs")).status_code == 200
    wrong = peer("198.51.100.3", WRONG)
    await spend(wrong)
    assert (await wrong.get("/v1/jobs")).status_code == 429
    for _ in range(3):
        r = await alice.get("/v1/jobs")
        assert r.status_code == 200, r.text
    assert (await peer("198.51.100.3", KEYS["bob"]).get("/v1/jobs")).status_code == 429


async def test_wrong_keys_on_open_paths_spend_the_budget_and_tell_nothing(peer):
    # Served as anonymous there, a wrong key must still count: else the open page (and its
    # rate limit, kept per client) would tell right keys from wrong ones for free.
    wrong = peer("198.51.100.4", WRONG)
    for _ in range(BUDGET):
        assert (await wrong.get("/")).status_code == 200
    assert (await wrong.get("/v1/jobs")).status_code == 429
    # A right key never used from here is not checked: the same answers as a wrong one.
    bob = peer("198.51.100.4", KEYS["bob"])
    assert (await bob.get("/v1/jobs")).status_code == 429
    assert (await bob.get("/")).status_code == 200
    # No key on an open path is no failed check.
    for _ in range(BUDGET + 1):
        assert (await peer("198.51.100.5").get("/")).status_code == 200
    assert (await peer("198.51.100.5", KEYS["bob"]).get("/v1/jobs")).status_code == 200


async def test_addresses_of_one_ipv6_64_share_a_budget(peer):
    await spend(peer("2001:db8:1:2::1", WRONG))
    assert (await peer("2001:db8:1:2:ffff::9", WRONG).get("/v1/jobs")).status_code == 429
    assert (await peer("2001:db8:1:3::1", WRONG).get("/v1/jobs")).status_code == 401


class Clock:
    """A clock the test sets."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


async def test_a_spent_budget_is_earned_back_over_the_window(anyio_backend):
    clock = Clock()
    throttle = FailureThrottle(budget=2, window_s=10.0, max_sources=10,
                               buckets=LocalBuckets(10, clock))
    spent = [await throttle.spend("a") for _ in range(3)]
    assert [s.wait for s in spent[:2]] == [0.0, 0.0]
    assert [s.emptied for s in spent[:2]] == [False, True]  # the second one is reported
    assert spent[2].wait == pytest.approx(5.0)  # one check every 5 s
    clock.now = 4.0
    assert (await throttle.spend("a")).wait == pytest.approx(1.0)
    clock.now = 5.0
    # Throttled again before the budget was full: counted, but reported only once.
    again = await throttle.spend("a")
    assert again.wait == 0.0 and not again.emptied
    assert (await throttle.spend("a")).wait > 0
    clock.now = 100.0
    assert [(await throttle.spend("a")).emptied for _ in range(2)] == [False, True]


async def test_a_right_key_gets_its_check_back(anyio_backend):
    clock = Clock()
    throttle = FailureThrottle(budget=2, window_s=600.0, max_sources=10,
                               buckets=LocalBuckets(10, clock))
    for _ in range(10):  # a right key each time: never throttled
        assert (await throttle.spend("a")).wait == 0.0
        await throttle.refund("a")
    assert [(await throttle.spend("a")).wait for _ in range(3)][2] > 0


async def test_the_tables_of_addresses_stay_bounded_and_keep_the_recent_ones(anyio_backend):
    clock = Clock()
    throttle = FailureThrottle(budget=1, window_s=60.0, max_sources=100,
                               buckets=LocalBuckets(100, clock))
    throttle.succeeded("10.0.0.1", b"alice-key", "alice")
    for i in range(10_000):
        clock.now = i / 1000
        await throttle.spend(f"10.1.{i // 256}.{i % 256}")
        if i % 50 == 0:  # alice keeps coming back
            throttle.succeeded("10.0.0.1", b"alice-key", "alice")
    assert len(throttle.buckets) == 100 and len(throttle.known_keys) == 1
    assert throttle.known("10.0.0.1", b"alice-key") == "alice"
    assert throttle.known("10.0.0.1", b"alice-kez") is None  # only the exact key
    clock.now = 10.0
    assert (await throttle.spend("10.1.39.15")).wait > 0  # the last one is still throttled
    assert throttle.known("10.1.0.0", b"alice-key") is None
    assert (await throttle.spend("10.1.0.0")).wait == 0.0  # forgotten: a full budget
    for i in range(200):
        throttle.succeeded(f"10.3.0.{i}", b"bob-key", "bob")
    assert len(throttle.known_keys) == 100 and throttle.known("10.0.0.1", b"alice-key") is None


def test_sources_are_addresses_ipv6_by_64_and_mapped_ipv4_as_ipv4():
    assert source_of("198.51.100.7") == "198.51.100.7"
    assert source_of("2001:db8::1") == source_of("2001:db8::ffff:1") == "2001:db8::/64"
    assert source_of("::ffff:198.51.100.7") == "198.51.100.7"
    assert source_of(None) == "-" and source_of("unix-socket") == "unix-socket"


def test_a_real_server_throttles_a_flood_of_wrong_keys_and_keeps_serving_alice():
    server = start_server(PLANNER_WORKERS="1", PLANNER_ACCESS__API_KEYS=API_KEYS,
                          PLANNER_ACCESS__AUTH_FAILURE_BUDGET=str(BUDGET))
    try:
        with httpx.Client(base_url=server.url, timeout=10) as c:
            alice = {"Authorization": f"Bearer {KEYS['alice']}"}
            assert c.get("/v1/jobs", headers=alice).status_code == 200
            wrong = {"Authorization": f"Bearer {WRONG}"}
            codes = [c.get("/v1/jobs", headers=wrong).status_code for _ in range(BUDGET + 20)]
            assert codes == [401] * BUDGET + [429] * 20
            r = c.get("/v1/jobs", headers=wrong)
            assert r.json()["code"] == "AUTH_THROTTLED" and int(r.headers["retry-after"]) >= 1
            assert c.get("/v1/jobs", headers=alice).status_code == 200
    finally:
        stop_server(server)


async def test_concurrent_wrong_keys_get_no_more_checks_than_the_budget(anyio_backend):
    # In shared mode each spend is a round trip to Redis: fifty guesses sent at once must
    # still get only BUDGET key checks (a look, then a take, let most of them through).
    sync = redis_or_skip()
    prefix = fresh_prefix()
    app = create_app(ServiceSettings(workers=1, access={"api_keys": API_KEYS,
                                                        "auth_failure_budget": BUDGET,
                                                        "auth_failure_window_s": 600},
                                     redis_url=REDIS_URL, shared={"redis_prefix": prefix}))
    try:
        async with app.router.lifespan_context(app), httpx.AsyncClient(
                transport=httpx.ASGITransport(app=app, client=("198.51.100.77", 40000)),
                base_url="http://planner",
                headers={"Authorization": f"Bearer {WRONG}"}) as guesser:
            answers = await asyncio.gather(*(guesser.get("/v1/jobs") for _ in range(50)))
        codes = [r.status_code for r in answers]
        assert codes.count(401) == BUDGET and codes.count(429) == 50 - BUDGET
    finally:
        delete_prefix(sync, prefix)
        sync.close()
