"""The throttle of failed key checks by source address, and what an address is."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
from collections import OrderedDict

from service.buckets import Buckets, LocalBuckets, Policy, Taken

# Keys a throttled source may still authenticate with: the last few that did so from it.
KNOWN_PER_SOURCE = 8


def source_of(host: str | None) -> str:
    """Whose budget a request spends: its IPv4 address, or its IPv6 /64 (a host usually
    holds a whole /64, and could otherwise take a fresh budget from each address)."""
    if not host:
        return "-"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host
    if isinstance(address, ipaddress.IPv6Address):
        if address.ipv4_mapped is not None:
            return str(address.ipv4_mapped)
        return str(ipaddress.IPv6Network((address, 64), strict=False))
    return str(address)


def digest(token: bytes) -> bytes:
    return hashlib.sha256(token).digest()


class FailureThrottle:
    """A token bucket of key checks per source, a right key's given back (so it counts the
    failed ones): ``budget`` at once, earned back over ``window_s``, in ``buckets`` (this
    process's, or in shared mode Redis's, so that a flood spread over the replicas spends
    one budget). The keys that authenticated from a source are this process's to
    remember: the last few per source, at most ``max_sources`` sources, the longest idle
    forgotten first."""

    def __init__(self, budget: int, window_s: float, max_sources: int,
                 buckets: Buckets | None = None) -> None:
        self.policy = Policy("auth", budget / window_s, budget)
        self.buckets = LocalBuckets(max_sources) if buckets is None else buckets
        self.max_sources = max_sources
        # SHA-256 of the keys that authenticated from a source, and their clients.
        self.known_keys: OrderedDict[str, tuple[tuple[bytes, str], ...]] = OrderedDict()

    async def spend(self, source: str) -> Taken:
        """Spend one check of the source's budget before a key is checked: taken at once,
        so that concurrent guesses cannot all pass a look at the budget (in shared mode
        each look is a round trip); ``wait`` > 0 if none was left."""
        return await self.buckets.take(source, self.policy)

    async def refund(self, source: str) -> None:
        """Give back the check a right key spent."""
        await self.buckets.take(source, self.policy, cost=-1.0)

    def known(self, source: str, token: bytes) -> str | None:
        """The client whose key ``token`` is, if that key authenticated from ``source``
        before: an exact match of a digest, so a throttled source learns nothing new."""
        found = None
        for seen, client in self.known_keys.get(source, ()):
            if hmac.compare_digest(seen, digest(token)):
                found = client
        return found

    def succeeded(self, source: str, token: bytes, client: str) -> None:
        known = self.known_keys.pop(source, ())
        seen = digest(token)
        if not known or known[-1][0] != seen:
            known = (*(k for k in known if k[0] != seen), (seen, client))[-KNOWN_PER_SOURCE:]
        self.known_keys[source] = known
        while len(self.known_keys) > self.max_sources:
            self.known_keys.popitem(last=False)
