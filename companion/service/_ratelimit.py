"""Token buckets (pure): how often one sender may make us answer, log, or parse.

A :class:`TokenBucket` holds at most ``burst`` tokens and gains ``rate_per_s`` tokens per second of the clock it
is given (the service clock); each allowed action takes one. :class:`PerSender` keeps one bucket per sender key
(a remote address) in a bounded table, and counts what it refused, so that a flood is visible in the status and
the log instead of in the event loop's latency. Defaults for refusals and log lines: 5/s, burst 10 (issue 11).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Generic, TypeVar

__all__ = ["DEFAULT_BURST", "DEFAULT_RATE_PER_S", "PerSender", "TokenBucket"]

DEFAULT_RATE_PER_S = 5.0
DEFAULT_BURST = 10.0

K = TypeVar("K")


@dataclass(slots=True)
class TokenBucket:
    """``rate_per_s`` tokens per second up to ``burst``; starts full."""

    rate_per_s: float
    burst: float
    tokens: float = -1.0
    t_s: float | None = None
    dropped: int = 0

    def __post_init__(self) -> None:
        if not (self.rate_per_s > 0 and self.burst >= 1):
            raise ValueError(f"token bucket needs rate_per_s > 0 and burst >= 1, got {self.rate_per_s}, {self.burst}")
        if self.tokens < 0:
            self.tokens = self.burst

    def take(self, now_s: float) -> bool:
        """One token if there is one (True); else count a drop (False). A clock that goes back adds nothing."""
        if self.t_s is not None and now_s > self.t_s:
            self.tokens = min(self.burst, self.tokens + (now_s - self.t_s) * self.rate_per_s)
        if self.t_s is None or now_s > self.t_s:
            self.t_s = now_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        self.dropped += 1
        return False


@dataclass(slots=True)
class PerSender(Generic[K]):
    """One :class:`TokenBucket` per sender, at most ``max_senders`` of them (the least recently used goes)."""

    rate_per_s: float = DEFAULT_RATE_PER_S
    burst: float = DEFAULT_BURST
    max_senders: int = 256
    buckets: dict[K, TokenBucket] = field(default_factory=dict)
    dropped: int = 0

    def allow(self, sender: K, now_s: float) -> bool:
        bucket = self.buckets.pop(sender, None)
        if bucket is None:
            bucket = TokenBucket(self.rate_per_s, self.burst)
            while len(self.buckets) >= self.max_senders:
                del self.buckets[next(iter(self.buckets))]
        self.buckets[sender] = bucket  # most recently used last
        ok = bucket.take(now_s)
        if not ok:
            self.dropped += 1
        return ok
