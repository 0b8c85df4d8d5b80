"""Per-client-address rate limits kept in the process (a token bucket per address).

Used for the open link: each visit may make a participant, so one address may visit at
most ``per_minute`` times a minute (bursts of as many); past it the answer is a 429 with
``Retry-After``. The limit is per server process; behind several processes each keeps
its own (set ``GIVEWAY_OPEN_LINK_VISITS_PER_MINUTE`` accordingly), and the study's
``max_participants`` caps the total anyway.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable

MAX_ADDRESSES = 50_000  # forget the least recently seen beyond this (bounded memory)


class AddressRateLimit:
    """``per_minute`` requests per address, refilled continuously; thread-safe."""

    def __init__(self, *, per_minute: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.rate = per_minute / 60.0
        self.burst = max(1.0, per_minute)
        self.clock = clock
        self._buckets: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self._lock = threading.Lock()

    def retry_after_s(self, address: str) -> int:
        """0 if ``address`` may go ahead now (and count it), else seconds to wait."""
        now = self.clock()
        with self._lock:
            tokens, updated = self._buckets.pop(address, (self.burst, now))
            tokens = min(self.burst, tokens + (now - updated) * self.rate)
            if tokens >= 1.0:
                self._buckets[address] = (tokens - 1.0, now)
                wait = 0
            else:
                self._buckets[address] = (tokens, now)
                wait = max(1, math.ceil((1.0 - tokens) / self.rate))
            while len(self._buckets) > MAX_ADDRESSES:
                self._buckets.popitem(last=False)
        return wait
