"""The shared mode's token buckets: in Redis, so that a limit holds deployment-wide."""

from __future__ import annotations

import asyncio
import logging
import time
from collections import OrderedDict
from dataclasses import dataclass

from redis.asyncio import Redis
from redis.exceptions import RedisError

from service.buckets import LocalBuckets, Policy, Taken

log = logging.getLogger("service.buckets")
# After a Redis failure, this process's own buckets serve for this long before one
# request asks Redis again: an outage holds up one request in this many seconds.
OUTAGE_PAUSE_S = 1.0
# A replica takes a fast policy's tokens from Redis this many seconds' worth at a time (at
# most a tenth of the burst) and spends them here: a client sending a hundred requests a
# second costs Redis a few scripts a second, not a hundred. A lease is spent within
# LEASE_TTL_S; what is left goes back with the next lease, if the bucket cannot have filled
# up since (it would have let those tokens go), and is dropped otherwise.
LEASE_S = 0.05
LEASE_TTL_S = 0.1

# KEYS[1]: the bucket (tokens, stamp, emptied). ARGV: rate, burst, cost, '1' to take up to
# cost whole tokens (a lease) rather than cost exactly, and tokens given back first (a
# lapsed lease's). On Redis's clock, so every replica refills alike; the key lapses once
# the bucket would be full again. Returns: {wait, tokens left, emptied, tokens taken}.
TAKE = """
local rate, burst, cost = tonumber(ARGV[1]), tonumber(ARGV[2]), tonumber(ARGV[3])
local up_to, back = ARGV[4] == '1', tonumber(ARGV[5])
local t = redis.call('TIME')
local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
local held = redis.call('HMGET', KEYS[1], 'tokens', 'stamp', 'emptied')
if cost <= 0 and not held[1] then return {'0', ARGV[2], 0, '0'} end
local tokens = tonumber(held[1]) or burst
local stamp = tonumber(held[2]) or now
local was_emptied = held[3] == '1'
tokens = math.min(burst, tokens + math.max(0, now - stamp) * rate + back)
if tokens >= burst then was_emptied = false end
local wait, emptied = 0, 0
if cost < 0 then
  tokens = math.min(burst, tokens - cost)
elseif tokens < 1 then
  wait = (1 - tokens) / rate
else
  if up_to then cost = math.min(cost, math.floor(tokens)) end
  tokens = tokens - cost
  if tokens < 1 and not was_emptied then emptied = 1; was_emptied = true end
end
redis.call('HSET', KEYS[1], 'tokens', string.format('%.17g', tokens),
           'stamp', string.format('%.17g', now), 'emptied', was_emptied and '1' or '0')
redis.call('PEXPIRE', KEYS[1], math.ceil((burst - tokens) / rate * 1000) + 1000)
return {string.format('%.17g', wait), string.format('%.17g', tokens), emptied,
        wait > 0 and '0' or string.format('%.17g', cost)}
"""


@dataclass
class _Lease:
    """Tokens taken from a bucket in Redis and not spent yet, what the bucket had left
    then, until when they may be spent, and until when the bucket cannot have filled up
    again (``time.monotonic``, from before the lease was asked for)."""

    tokens: int
    left: float
    until: float
    unfilled_until: float

    def back(self, now: float) -> int:
        """The tokens to give back with the next lease. Until the bucket can be full again,
        giving them back leaves it as if they were never taken; later, they might take it
        past its burst."""
        return self.tokens if now < self.unfilled_until else 0


def lease_size(policy: Policy) -> int:
    """Tokens a replica takes at once: LEASE_S of the rate, at most a tenth of the burst
    (1 for a slow policy, which Redis then counts take by take)."""
    return max(1, min(int(policy.rate * LEASE_S), policy.burst // 10))


class RedisBuckets:
    """Buckets in Redis under ``prefix``. A take spends this replica's lease of the
    bucket's tokens if it holds one, else takes a new lease (``lease_size``, a lapsed
    lease's tokens given back in the same script); the takes that come meanwhile wait for
    it, and share its refusal if the bucket had none. Looks and refunds go to Redis as
    they come. While Redis fails, the ``fallback`` (this process's) serves, so a limit
    still holds per replica; once a call has failed, Redis is asked again by one request
    at a time, every OUTAGE_PAUSE_S, so an outage holds up one request a second rather than
    every one. At most ``fallback.max_keys`` leases are kept, the longest idle dropped
    first."""

    def __init__(self, redis: Redis, prefix: str, fallback: LocalBuckets) -> None:
        self._prefix, self.fallback = prefix, fallback
        self._take = redis.register_script(TAKE)
        self._healthy, self._probing, self._paused_until = True, False, 0.0
        self._leases: OrderedDict[str, _Lease] = OrderedDict()
        # Buckets whose next lease is being taken, and what that take found if it was a
        # refusal: the takes meanwhile wait for it rather than each take a lease of their
        # own (emptying the bucket between them), or each hear the same refusal in turn.
        self._granting: dict[str, asyncio.Future[Taken | None]] = {}

    async def take(self, key: str, policy: Policy, cost: float = 1.0) -> Taken:
        bucket = f"{self._prefix}:{policy.name}:{key}"
        if cost != 1.0:
            return await self._redis_take(bucket, key, policy, cost)
        while (granting := self._granting.get(bucket)) is not None:
            refused = await asyncio.shield(granting)
            if refused is not None:
                return refused
        lease = self._leases.get(bucket)
        now = time.monotonic()
        if lease is not None and lease.tokens >= 1 and now < lease.until:
            lease.tokens -= 1
            self._leases.move_to_end(bucket)
            return Taken(0.0, lease.left + lease.tokens)
        size = lease_size(policy)
        if size == 1:
            return await self._redis_take(bucket, key, policy, 1.0)
        back = self._leases.pop(bucket).back(now) if lease is not None else 0
        self._granting[bucket] = granting = asyncio.get_running_loop().create_future()
        taken = None
        try:
            taken = await self._redis_take(bucket, key, policy, 1.0, size, back)
            return taken
        finally:
            del self._granting[bucket]
            granting.set_result(taken if taken is not None and taken.wait > 0 else None)

    async def _redis_take(self, bucket: str, key: str, policy: Policy, cost: float,
                          size: int = 0, back: int = 0) -> Taken:
        """One script: ``cost`` tokens, or with ``size`` up to that many, one of them spent
        now and the rest kept as this replica's lease; ``back`` tokens given back first."""
        if not self._healthy and (self._probing or time.monotonic() < self._paused_until):
            return await self.fallback.take(key, policy, cost)
        probing = not self._healthy
        self._probing = probing
        asked = time.monotonic()
        try:
            wait, left, emptied, taken = await self._take(
                keys=[bucket], args=[policy.rate, policy.burst, size or cost,
                                     "1" if size else "0", back])
        except RedisError as exc:
            if self._healthy:
                log.warning("rate buckets in Redis unreachable (%s); this replica's own "
                            "serve until it answers", type(exc).__name__)
            self._healthy, self._paused_until = False, time.monotonic() + OUTAGE_PAUSE_S
            return await self.fallback.take(key, policy, cost)
        finally:
            if probing:
                self._probing = False
        if not self._healthy:
            log.info("rate buckets in Redis reachable again")
            self._healthy = True
        spare = int(float(taken)) - 1 if size else 0
        if spare > 0:
            # Its time to be spent runs from its arrival (a slow reply must not leave it
            # lapsed at once); the bucket, without it, could have filled up sooner.
            self._leases[bucket] = _Lease(
                spare, float(left), time.monotonic() + LEASE_TTL_S,
                asked + (policy.burst - float(left) - spare) / policy.rate)
            self._leases.move_to_end(bucket)
            while len(self._leases) > self.fallback.max_keys:
                self._leases.popitem(last=False)
        return Taken(float(wait), float(left) + max(spare, 0), bool(int(emptied)))
