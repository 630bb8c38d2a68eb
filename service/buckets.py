"""Token buckets for the rate limits and the failed-key throttle, and this process's own
(redis_buckets holds the shared mode's, which every replica takes from alike)."""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class Policy:
    """A token bucket's shape: ``rate`` tokens a second earned back, ``burst`` at most.
    Announced as the IETF draft's RateLimit-Policy: quota ``burst`` per window
    ``burst / rate`` seconds (a token every ``window / quota`` seconds)."""

    name: str
    rate: float
    burst: int

    @property
    def header(self) -> str:
        return f'"{self.name}";q={self.burst};w={max(1, math.ceil(self.burst / self.rate))}'


@dataclass(frozen=True)
class Taken:
    """What a take found: ``wait`` 0 if a token was there (and ``cost`` of them were
    taken), else the seconds until one is; the tokens ``left``; ``emptied`` if this take
    left the bucket without a whole token for the first time since it was last full."""

    wait: float
    left: float
    emptied: bool = False


class Buckets(Protocol):
    async def take(self, key: str, policy: Policy, cost: float = 1.0) -> Taken:
        """Take ``cost`` tokens from ``key``'s bucket if it holds one (0: only look, and a
        key without a bucket gets none; below 0: give that many back, up to the burst)."""


@dataclass
class _Bucket:
    tokens: float
    stamp: float
    emptied: bool = False


class LocalBuckets:
    """This process's buckets, at most ``max_keys`` of them, the longest idle dropped
    first (a dropped bucket is full again, which only ever lets a request through)."""

    def __init__(self, max_keys: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.max_keys, self.clock = max_keys, clock
        self.buckets: OrderedDict[str, _Bucket] = OrderedDict()

    def __len__(self) -> int:
        return len(self.buckets)

    async def take(self, key: str, policy: Policy, cost: float = 1.0) -> Taken:
        key = f"{policy.name}:{key}"  # one bucket per policy and key, as in Redis
        if cost <= 0 and key not in self.buckets:
            return Taken(0.0, float(policy.burst))  # full: a look or refund keeps nothing
        bucket = self.buckets.pop(key, None) or _Bucket(float(policy.burst), self.clock())
        self.buckets[key] = bucket  # most recent last
        while len(self.buckets) > self.max_keys:
            self.buckets.popitem(last=False)
        return self._take(bucket, policy, cost)

    def _take(self, bucket: _Bucket, policy: Policy, cost: float) -> Taken:
        now = self.clock()
        bucket.tokens = min(policy.burst, bucket.tokens + (now - bucket.stamp) * policy.rate)
        bucket.stamp = now
        if bucket.tokens >= policy.burst:
            bucket.emptied = False
        if cost < 0:
            bucket.tokens = min(policy.burst, bucket.tokens - cost)
            return Taken(0.0, bucket.tokens)
        if bucket.tokens < 1.0:
            return Taken((1.0 - bucket.tokens) / policy.rate, bucket.tokens)
        bucket.tokens -= cost
        emptied = bucket.tokens < 1.0 and not bucket.emptied
        bucket.emptied |= emptied
        return Taken(0.0, bucket.tokens, emptied)
