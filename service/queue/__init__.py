"""The work queue between the API and the workers: the JobQueue contract both modes implement."""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Literal, Protocol

from service.store import JobState

# What became of a job offered to the queue.
Admission = Literal["queued", "full", "client_full"]


def admission(waiting: int, own: int, limit: int, share: int,
              reserve: int | None = None) -> Admission:
    """Whether a client with ``own`` of the ``waiting`` jobs may queue one more. Fairness
    that leaves no slot idle: a client alone may fill the queue up to ``limit``; past
    ``share`` of its own it waits only while other clients have jobs waiting, and a client
    below its share still gets in when the queue is full, into a ``reserve`` of slots
    beyond ``limit`` (default: ``share``, at most ``limit``), so that one busy client never
    locks out another."""
    if reserve is None:
        reserve = min(share, limit)
    if waiting >= limit + reserve:
        return "full"
    if own >= share:
        if waiting > own:
            return "client_full"
        if waiting >= limit:
            return "full"
    return "queued"


# A held submission looks again at least this often: a wake can go to a waiter that cannot
# use the slot (its client is at its share) or be lost with a pub/sub message. Each look
# is a script in shared mode, so a crowd held at once looks again a few times a second.
LOOK_AGAIN_S = 0.5


class Wakeups:
    """Waiters for a freed slot, oldest first: each ``wake_one`` wakes one of them."""

    def __init__(self) -> None:
        self._waiters: deque[asyncio.Future[None]] = deque()

    async def wait(self, timeout: float) -> None:
        """Until woken, or ``timeout`` (at most LOOK_AGAIN_S) has passed."""
        waiter = asyncio.get_running_loop().create_future()
        self._waiters.append(waiter)
        try:
            async with asyncio.timeout(min(timeout, LOOK_AGAIN_S)):
                await waiter
        except TimeoutError:
            pass
        finally:
            if waiter.cancelled() or not waiter.done():
                with contextlib.suppress(ValueError):  # a wake popped it first
                    self._waiters.remove(waiter)

    def wake_one(self) -> None:
        while self._waiters:
            waiter = self._waiters.popleft()
            if not waiter.done():
                waiter.set_result(None)
                return


@dataclass(frozen=True)
class Claim:
    """A job a worker node has taken; ``token`` is the queue's handle on it."""

    job_id: str
    client: str
    token: str = ""
    takeover: bool = False  # it was running on a node that stopped answering


@dataclass(frozen=True)
class Started:
    """A claimed job and its record as the claim marked it running: None if the job store
    no longer has it; a job that had finished comes as it was."""

    claim: Claim
    job: JobState | None


@dataclass(frozen=True)
class NodeBeat:
    """A worker node's heartbeat: it is alive, with this many processes, this many busy."""

    node: str
    processes: int
    busy: int


@dataclass(frozen=True)
class Load:
    """What a Retry-After is reckoned from, read in one step."""

    depth: int  # jobs waiting for a worker, across the deployment
    queued_work: float  # the work of every job waiting
    seconds_per_work: float | None  # over the last 50 jobs (their seconds over their work)
    workers: int  # worker processes of live nodes


class JobQueue(Protocol):
    """Every call may raise StoreUnavailable if the queue's backing store is down."""

    async def put(self, job_id: str, client: str, limit: int, client_limit: int,
                  reserve: int | None = None, work: float = 1.0) -> Admission:
        """Queue the job as ``admission`` says, in one step with the counts it reads;
        ``work`` is its size (limits.plan_work), kept while it waits or runs."""

    async def admit(self, job: JobState, limit: int, client_limit: int,
                    reserve: int | None = None) -> Admission:
        """``put`` the new job, keeping it in the job store the queue was made with (as
        its ``add``) if it is queued, in one step: a refused job leaves no trace in
        either."""

    async def withdraw(self, job_id: str, client: str) -> bool:
        """Take a waiting job out of the queue (a cancel); False if a worker has it."""

    async def take(self, node: str, timeout: float) -> Claim | None:
        """The next job for ``node``, or one a dead node held; None after ``timeout``."""

    async def start(self, node: str, timeout: float) -> Started | None:
        """``take`` the next job and, in the same step, mark it running in the job store
        the queue was made with: status running, started now, one more attempt (a job
        that finished meanwhile is left as it is)."""

    async def room(self, timeout: float) -> None:
        """Return once a slot may have freed (a job taken or withdrawn), or after
        ``timeout``: a full queue's held submissions try again then."""

    async def done(self, claim: Claim, busy_s: float | None = None) -> None:
        """The claimed job has ended; nobody need take it over. ``busy_s``: how long it took
        its worker, recorded as ``record_duration`` does, in the same step."""

    async def hand_back(self, claim: Claim) -> None:
        """Put a claimed job back in the queue (its node is stopping)."""

    async def keep(self, node: str, claims: list[Claim], beat: NodeBeat) -> None:
        """Heartbeat: the node is alive and still works on ``claims``."""

    async def depth(self) -> int:
        """Jobs waiting for a worker, across the deployment."""

    async def live_workers(self) -> tuple[int, int]:
        """Worker processes of live nodes, and how many of them are busy."""

    async def cancel(self, job_id: str) -> None:
        """Tell whichever node runs the job to stop it."""

    def cancels(self) -> AsyncIterator[str]:
        """Ids of jobs someone asked to cancel, as they come."""

    async def record_duration(self, seconds: float, work: float = 1.0) -> None:
        """A job of this ``work`` ran this long: for Retry-After estimates."""

    async def load(self) -> Load:
        """The jobs waiting, their work, the seconds a unit of work took over the last 50
        jobs (None if none ran), and the live workers, at once."""

    async def close(self) -> None:
        """Release connections."""
