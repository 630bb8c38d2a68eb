"""The shared mode's token buckets: in Redis, so that a limit holds deployment-wide."""

from __future__ import annotations

import logging
import time

from redis.asyncio import Redis
from redis.exceptions import RedisError

from service.buckets import LocalBuckets, Policy, Taken

log = logging.getLogger("service.buckets")
# After a Redis failure, this process's own buckets serve for this long before one
# request asks Redis again: an outage holds up one request in this many seconds.
OUTAGE_PAUSE_S = 1.0

# KEYS[1]: the bucket (tokens, stamp, emptied). ARGV: rate, burst, cost. On Redis's clock,
# so every replica refills alike; the key lapses once the bucket would be full again.
TAKE = """
local rate, burst, cost = tonumber(ARGV[1]), tonumber(ARGV[2]), tonumber(ARGV[3])
local t = redis.call('TIME')
local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
local held = redis.call('HMGET', KEYS[1], 'tokens', 'stamp', 'emptied')
if cost <= 0 and not held[1] then return {'0', ARGV[2], 0} end
local tokens = tonumber(held[1]) or burst
local stamp = tonumber(held[2]) or now
local was_emptied = held[3] == '1'
tokens = math.min(burst, tokens + math.max(0, now - stamp) * rate)
if tokens >= burst then was_emptied = false end
local wait, emptied = 0, 0
if cost < 0 then
  tokens = math.min(burst, tokens - cost)
elseif tokens < 1 then
  wait = (1 - tokens) / rate
else
  tokens = tokens - cost
  if tokens < 1 and not was_emptied then emptied = 1; was_emptied = true end
end
redis.call('HSET', KEYS[1], 'tokens', string.format('%.17g', tokens),
           'stamp', string.format('%.17g', now), 'emptied', was_emptied and '1' or '0')
redis.call('PEXPIRE', KEYS[1], math.ceil((burst - tokens) / rate * 1000) + 1000)
return {string.format('%.17g', wait), string.format('%.17g', tokens), emptied}
"""


class RedisBuckets:
    """Buckets in Redis under ``prefix``, one script a take. While Redis fails, the
    ``fallback`` (this process's) serves, so a limit still holds per replica; once a call
    has failed, Redis is asked again by one request at a time, every OUTAGE_PAUSE_S, so an
    outage holds up one request a second rather than every one."""

    def __init__(self, redis: Redis, prefix: str, fallback: LocalBuckets) -> None:
        self._prefix, self.fallback = prefix, fallback
        self._take = redis.register_script(TAKE)
        self._healthy, self._probing, self._paused_until = True, False, 0.0

    async def take(self, key: str, policy: Policy, cost: float = 1.0) -> Taken:
        if not self._healthy and (self._probing or time.monotonic() < self._paused_until):
            return await self.fallback.take(key, policy, cost)
        probing = not self._healthy
        self._probing = probing
        try:
            wait, left, emptied = await self._take(
                keys=[f"{self._prefix}:{policy.name}:{key}"],
                args=[policy.rate, policy.burst, cost])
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
        return Taken(float(wait), float(left), bool(int(emptied)))
