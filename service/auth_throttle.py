"""The throttle of failed key checks by source address, and what an address is."""

from __future__ import annotations

import ipaddress
from collections import OrderedDict
from dataclasses import dataclass

# Clients a throttled source may still authenticate as: the last few that did so from it.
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
    known: tuple[str, ...] = ()


class FailureThrottle:
    """A token bucket of failed key checks per source: ``budget`` at once, earned back over
    ``window_s``. At most ``max_sources`` sources are kept, the longest idle dropped first."""

    def __init__(self, budget: int, window_s: float, max_sources: int) -> None:
        self.budget, self.rate, self.max_sources = budget, budget / window_s, max_sources
        self.sources: OrderedDict[str, Source] = OrderedDict()

    def _refreshed(self, source: str, now: float) -> Source:
        entry = self.sources.pop(source, None) or Source(float(self.budget), now)
        entry.checks = min(self.budget, entry.checks + (now - entry.stamp) * self.rate)
        entry.stamp = now
        self.sources[source] = entry
        while len(self.sources) > self.max_sources:
            self.sources.popitem(last=False)
        return entry

    def wait(self, source: str, now: float) -> float:
        """0 if the source may have any key checked, else the seconds until it may."""
        entry = self._refreshed(source, now)
        return 0.0 if entry.checks >= 1.0 else (1.0 - entry.checks) / self.rate

    def known(self, source: str) -> tuple[str, ...]:
        entry = self.sources.get(source)
        return entry.known if entry else ()

    def failed(self, source: str, now: float) -> bool:
        """Count a failed check; True if it spent the source's last one."""
        entry = self._refreshed(source, now)
        entry.checks = max(0.0, entry.checks - 1.0)
        return entry.checks < 1.0

    def succeeded(self, source: str, client: str, now: float) -> None:
        entry = self._refreshed(source, now)
        if entry.known[-1:] != (client,):
            entry.known = (*(n for n in entry.known if n != client), client)[-KNOWN_PER_SOURCE:]
