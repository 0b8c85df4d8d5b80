"""Rate limits shared by every process of a deployment: token buckets in the database.

``giveway serve --workers N`` runs N processes, and several hosts may serve one study; a
limit kept in each process's memory would allow N times the configured rate. A bucket
is a row of ``rate_buckets``: the tokens left at ``updated_at`` (seconds since the epoch;
the hosts' clocks must agree, as for the leases). Taking a token is one UPDATE that
refills and spends in SQL, so concurrent processes never both spend the last token
(SQLite's write lock, PostgreSQL's row lock); a first visit inserts the row (a lost race
with another process's insert is retried as an update).
"""

from __future__ import annotations

import math
import time

from sqlalchemy import case, delete, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from study.models import RateBucket


def take_token(session: Session, *, key: str, per_minute: float, now: float | None = None) -> int:
    """0 if ``key`` may go ahead (a token is spent and committed), else seconds to wait.

    ``per_minute`` tokens a minute, refilled continuously, at most ``per_minute`` at once.
    """
    rate = per_minute / 60.0
    burst = max(1.0, per_minute)
    now = time.time() if now is None else now
    refilled = RateBucket.tokens + (now - RateBucket.updated_at) * rate
    available = case((refilled > burst, burst), else_=refilled)
    for _ in range(3):
        spent = session.execute(
            update(RateBucket)
            .where(RateBucket.key == key, available >= 1.0)
            .values(tokens=available - 1.0, updated_at=now)
            .execution_options(synchronize_session=False)
        )
        if spent.rowcount:  # type: ignore[attr-defined]
            session.commit()
            return 0
        row = session.execute(
            select(RateBucket.tokens, RateBucket.updated_at).where(RateBucket.key == key)
        ).one_or_none()
        if row is not None:  # the bucket is empty
            session.commit()
            tokens = min(burst, row.tokens + (now - row.updated_at) * rate)
            return max(1, math.ceil((1.0 - tokens) / rate))
        # A full bucket is as good as none: forget those (bounded table), start this one.
        session.execute(delete(RateBucket).where(RateBucket.updated_at < now - burst / rate))
        session.add(RateBucket(key=key, tokens=burst - 1.0, updated_at=now))
        try:
            session.commit()
            return 0
        except IntegrityError:  # another process inserted it first: spend from that one
            session.rollback()
    return 1
