"""Per-client-address rate limits, shared by every process of the deployment.

Used for the open link: each visit may make a participant, so one address may visit at
most ``per_minute`` times a minute (bursts of as many); past it the answer is a 429 with
``Retry-After``. The buckets live in the study database (``study.rate_buckets``), so the
limit holds for the deployment as a whole, whatever ``--workers`` and however many hosts.
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from study.rate_buckets import take_token


class AddressRateLimit:
    """``per_minute`` requests per client address for the limit called ``name``."""

    def __init__(self, *, per_minute: float, name: str) -> None:
        self.per_minute = per_minute
        self.name = name

    def retry_after_s(self, session: Session, address: str) -> int:
        """0 if ``address`` may go ahead now (and count it), else seconds to wait."""
        key = f"{self.name}:{address}"[:300]
        return take_token(session, key=key, per_minute=self.per_minute)
