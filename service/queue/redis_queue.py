"""The shared mode's queue: per-client lines in Redis, handed out fairly by Lua scripts.

Each client's waiting jobs form a line (a sorted set by arrival), and a take gives the
next free worker to the waiting client with the fewest running jobs deployment-wide, the
least recently served first among equals, as the embedded queue does. A take is one
script, so two nodes never get the same job. A taken job is a claim with a lease on
Redis's clock: every heartbeat renews its node's leases, and a take hands out a job whose
lease lapsed (its node stopped answering) before any waiting one. A doorbell list, rung
once per queued job, lets idle nodes block in BLPOP instead of polling.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
import uuid
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AbstractContextManager

from redis.asyncio import Redis

from service.lua import script
from service.queue import Admission, Claim, Load, NodeBeat, Started, Wakeups
from service.settings import ServiceSettings
from service.store import JobState
from service.store.redis_store import RedisJobStore, job_from_hash

log = logging.getLogger("service.queue")
# The scripts, and the keys and invariants they keep together: service/queue/lua/README.md.
# Every queue script but BEAT and LIVE starts with the prelude lines.lua (KEYS[1..9], ARGV[1]).
PUT = script("queue/lines", "store/keep_job_fn", "queue/put")
TAKE = script("queue/lines", "queue/take_fn", "queue/take")
START = script("queue/lines", "queue/take_fn", "queue/start")
WITHDRAW = script("queue/lines", "queue/withdraw")
DONE = script("queue/lines", "queue/done")
HAND_BACK = script("queue/lines", "queue/hand_back")
KEEP = script("queue/lines", "queue/keep")
BEAT = script("queue/beat")
LIVE = script("queue/live_fn", "queue/live")
LOAD = script("queue/lines", "queue/live_fn", "queue/load")


class RedisQueue:
    def __init__(self, redis: Redis, settings: ServiceSettings,
                 unavailable: Callable[[], AbstractContextManager[None]],
                 store: RedisJobStore) -> None:
        # The store of admitted jobs, on this same connection: PUT writes its record.
        self._store = store
        self._redis = redis
        self._settings = settings
        self._unavailable = unavailable
        p = settings.shared.redis_prefix
        self._p = p
        self._waiting, self._doorbell = f"{p}:waiting", f"{p}:doorbell"
        self._keys = [self._waiting, f"{p}:lines", f"{p}:running", f"{p}:served",
                      f"{p}:claims", f"{p}:held", f"{p}:seq", self._doorbell, f"{p}:work"]
        self._line = f"{p}:line:"
        self._channel, self._runs = f"{p}:cancel", f"{p}:runs"  # "seconds work" of the last 50
        self._room_channel = f"{p}:room"  # a job left the queue: a held submission may enter
        self._rooms = Wakeups()
        self._room_listener: asyncio.Task | None = None
        self._closed = False
        self._nodes, self._node_prefix = f"{p}:nodes", f"{p}:node:"
        self._put, self._take, self._withdraw, self._done, self._hand_back, self._keep = (
            redis.register_script(s) for s in (PUT, TAKE, WITHDRAW, DONE, HAND_BACK, KEEP))
        self._start = redis.register_script(START)
        self._start_name = self._new_start_name()
        self._load = redis.register_script(LOAD)
        self._beat = redis.register_script(BEAT)
        self._live = redis.register_script(LIVE)
        # A BLPOP must end before the socket timeout; it also bounds how long a lapsed
        # claim waits for an idle node that has no new job to wake it.
        self._block_s = min(1.0, settings.shared.redis_timeout_s / 2)

    async def _run(self, script, *args: object, extra_keys: Sequence[str] = ()):
        return await script(keys=[*self._keys, *extra_keys], args=[self._line, *args])

    async def put(self, job_id: str, client: str, limit: int, client_limit: int,
                  reserve: int | None = None, work: float = 1.0) -> Admission:
        with self._unavailable():
            return await self._run(self._put, limit, client_limit, job_id, client, time.time(),
                                   "" if reserve is None else reserve, work)

    async def admit(self, job: JobState, limit: int, client_limit: int,
                    reserve: int | None = None) -> Admission:
        # PUT with the store's own record of the job, written only if it is queued.
        record = self._store.record(job)
        with self._unavailable():
            return await self._run(self._put, limit, client_limit, job.id, job.client,
                                   time.time(), "" if reserve is None else reserve, job.work,
                                   *record.args, extra_keys=record.keys)

    async def withdraw(self, job_id: str, client: str) -> bool:
        with self._unavailable():
            return bool(await self._run(self._withdraw, job_id, client, self._room_channel))

    async def room(self, timeout: float) -> None:
        # Slots free on whichever node takes a job: its script says so on the room channel,
        # which one listener per process hears for all the submissions held here.
        listener = self._room_listener
        if not self._closed and (listener is None or listener.done()
                                 or listener.get_loop() is not asyncio.get_running_loop()):
            self._room_listener = asyncio.create_task(self._listen_rooms())
        await self._rooms.wait(timeout)

    async def _listen_rooms(self) -> None:
        async for _ in self._messages(self._room_channel, "room"):
            self._rooms.wake_one()

    async def _messages(self, channel: str, what: str) -> AsyncIterator[str]:
        """Every message published on ``channel``, resubscribing when the connection drops
        (the cancels in the meantime are lost; held submissions look again on their own)."""
        while True:
            try:
                async with self._redis.pubsub() as pubsub:
                    await pubsub.subscribe(channel)
                    while True:
                        message = await pubsub.get_message(ignore_subscribe_messages=True,
                                                           timeout=1.0)
                        if message is not None and message["type"] == "message":
                            yield message["data"]
            except Exception as exc:  # a listener that stopped would stop for good
                log.warning("%s channel lost (%s); resubscribing", what, type(exc).__name__)
                await asyncio.sleep(1.0)

    async def take(self, node: str, timeout: float) -> Claim | None:
        found = await self._claim(self._take, node, timeout, list)
        return None if found is None else _claim(found)

    async def start(self, node: str, timeout: float) -> Started | None:
        # Each run of the script is stamped when it runs, and named: redis-py resends a
        # script whose reply timed out, and a call that failed is followed by another; the
        # run under a name that started a job answers with it again rather than start a
        # second (the first would be left claimed, marked with an attempt it never made).
        # A run that found nothing leaves its name free, so one name serves until a job
        # comes back.
        def args() -> list:
            return [self._store.prefix, json.dumps(time.time()), self._start_name]

        found = await self._claim(self._start, node, timeout, args)
        if found is None:
            return None
        self._start_name = self._new_start_name()
        flat = found[4]
        return Started(_claim(found), job_from_hash(dict(zip(flat[::2], flat[1::2],
                                                             strict=True))))

    def _new_start_name(self) -> str:
        return f"{self._p}:start:{uuid.uuid4().hex}"

    async def _claim(self, script, node: str, timeout: float,
                     args: Callable[[], list]) -> list | None:
        """``script``'s answer for the next job (``args()`` its last arguments, made anew
        for each run), blocking on the doorbell up to ``timeout`` while none waits."""
        deadline = time.monotonic() + timeout
        with self._unavailable():
            while True:
                found = await self._run(script, node, self._settings.shared.claim_idle_s,
                                        self._room_channel, *args())
                if found:
                    if found[3]:
                        log.warning("taking over job %s from a node that stopped answering",
                                    found[0])
                    return found
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                await self._redis.blpop([self._doorbell],
                                        timeout=round(max(0.01, min(left, self._block_s)), 3))

    async def done(self, claim: Claim, busy_s: float | None = None) -> None:
        if not claim.token:
            return
        with self._unavailable():
            await self._run(self._done, claim.token, claim.job_id,
                            "" if busy_s is None else repr(busy_s), extra_keys=[self._runs])

    async def hand_back(self, claim: Claim) -> None:
        with self._unavailable():
            await self._run(self._hand_back, claim.token or "", claim.job_id, claim.client,
                            time.time())

    async def keep(self, node: str, claims: list[Claim], beat: NodeBeat) -> None:
        ttl_ms = int(max(3 * self._settings.shared.heartbeat_s, 1.0) * 1000)
        tokens = [c.token for c in claims if c.token]
        with self._unavailable():
            if tokens:
                await self._run(self._keep, node, self._settings.shared.claim_idle_s, *tokens)
            await self._beat(keys=[f"{self._node_prefix}{node}", self._nodes],
                             args=[json.dumps({"processes": beat.processes, "busy": beat.busy}),
                                   ttl_ms, node])

    async def depth(self) -> int:
        with self._unavailable():
            return int(await self._redis.zcard(self._waiting))

    async def live_workers(self) -> tuple[int, int]:
        with self._unavailable():
            return _workers(await self._live(keys=[self._nodes], args=[self._node_prefix]))

    async def cancel(self, job_id: str) -> None:
        with self._unavailable():
            await self._redis.publish(self._channel, job_id)

    def cancels(self) -> AsyncIterator[str]:
        return self._messages(self._channel, "cancel")

    async def load(self) -> Load:
        with self._unavailable():
            depth, work, runs, beats = await self._run(self._load, self._node_prefix,
                                                       extra_keys=(self._runs, self._nodes))
        return Load(int(depth), float(work), _seconds_per_work(runs), _workers(beats)[0])

    async def record_duration(self, seconds: float, work: float = 1.0) -> None:
        with self._unavailable():
            async with self._redis.pipeline(transaction=True) as pipe:
                pipe.lpush(self._runs, f"{seconds} {work}")
                pipe.ltrim(self._runs, 0, 49)
                await pipe.execute()

    async def close(self) -> None:
        # The store closes the shared connection.
        self._closed = True
        listener = self._room_listener
        if listener is not None and listener.get_loop() is asyncio.get_running_loop():
            listener.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await listener


def _claim(found: list) -> Claim:
    job_id, client, token, takeover = found[:4]
    return Claim(job_id, client, token, takeover=bool(takeover))


def _workers(beats: list[str | None]) -> tuple[int, int]:
    """Worker processes and busy ones in the heartbeats of live nodes."""
    found = [json.loads(v) for v in beats if v]
    return sum(b["processes"] for b in found), sum(b["busy"] for b in found)


def _seconds_per_work(runs: list[str]) -> float | None:
    """The runs' seconds over their work ("seconds work" each), if any ran."""
    pairs = [v.split() for v in runs]
    work = sum(float(w) for _, w in pairs)
    return sum(float(s) for s, _ in pairs) / work if pairs and work > 0 else None
