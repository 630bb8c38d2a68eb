"""The throttle of failed key checks by source address, and what an address is."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
from collections import OrderedDict
from dataclasses import dataclass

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


@dataclass
class Source:
    checks: float  # failed checks it may still make
    stamp: float
    # SHA-256 of the keys that authenticated from it, and their clients.
    known: tuple[tuple[bytes, str], ...] = ()
    reported: bool = False  # its throttling has been logged


def digest(token: bytes) -> bytes:
    return hashlib.sha256(token).digest()


class FailureThrottle:
    """A token bucket of failed key checks per source: ``budget`` at once, earned back over
    ``window_s``. Only sources with a failure or a known key are kept, at most
    ``max_sources`` of them, the longest idle dropped first."""

    def __init__(self, budget: int, window_s: float, max_sources: int) -> None:
        self.budget, self.rate, self.max_sources = budget, budget / window_s, max_sources
        self.sources: OrderedDict[str, Source] = OrderedDict()

    def _refill(self, entry: Source, now: float) -> None:
        entry.checks = min(self.budget, entry.checks + (now - entry.stamp) * self.rate)
        entry.stamp = now
        if entry.checks >= self.budget:
            entry.reported = False

    def _entry(self, source: str, now: float) -> Source:
        entry = self.sources.pop(source, None) or Source(float(self.budget), now)
        self._refill(entry, now)
        self.sources[source] = entry
        while len(self.sources) > self.max_sources:
            self.sources.popitem(last=False)
        return entry

    def wait(self, source: str, now: float) -> float:
        """0 if the source may have any key checked, else the seconds until it may."""
        entry = self.sources.get(source)
        if entry is None:
            return 0.0
        self._refill(entry, now)
        return 0.0 if entry.checks >= 1.0 else (1.0 - entry.checks) / self.rate

    def known(self, source: str, token: bytes) -> str | None:
        """The client whose key ``token`` is, if that key authenticated from ``source``
        before: an exact match of a digest, so a throttled source learns nothing new."""
        entry = self.sources.get(source)
        found = None
        for seen, client in entry.known if entry else ():
            if hmac.compare_digest(seen, digest(token)):
                found = client
        return found

    def failed(self, source: str, now: float) -> bool:
        """Count a failed check; True the first time the source is throttled since its
        budget was last full (the moment to log it)."""
        entry = self._entry(source, now)
        entry.checks = max(0.0, entry.checks - 1.0)
        if entry.checks < 1.0 and not entry.reported:
            entry.reported = True
            return True
        return False

    def succeeded(self, source: str, token: bytes, client: str, now: float) -> None:
        entry = self._entry(source, now)
        seen = digest(token)
        if not entry.known or entry.known[-1][0] != seen:
            kept = tuple(k for k in entry.known if k[0] != seen)
            entry.known = (*kept, (seen, client))[-KNOWN_PER_SOURCE:]
