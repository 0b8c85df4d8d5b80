"""What a client may send on the run socket before its meaning is looked at.

Every incoming message passes :func:`parse_message` (size, UTF-8, JSON, a flat object of
plain values, numbers a float can hold, text without lone surrogates) and spends from the
connection's :class:`MessageBudget`. A message that fails closes the connection with the
code documented in docs/protocol.md ("Close codes"); the run loop never sees it, so no
input can raise inside the loop (RecursionError, OverflowError, UnicodeEncodeError).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from typing import Any

CLOSE_MALFORMED = 4400  # not JSON, not a JSON object, or values no client sends
CLOSE_TOO_LARGE = 4413  # a message over settings.max_message_bytes
CLOSE_TOO_MANY = 4429  # the connection spent its message budget

MAX_DEPTH = 4  # the protocol's messages are flat objects; lists of a few numbers at most
MAX_SAFE_INTEGER = 2**53  # larger integers lose precision as floats (and overflow at 10**309)


class ProtocolClose(Exception):
    """Ends the connection with a close code (fatal protocol error)."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


def parse_message(message: Mapping[str, Any], *, max_bytes: int) -> dict[str, Any]:
    """The JSON object of an ASGI ``websocket.receive`` message; :class:`ProtocolClose` if bad."""
    raw = message.get("text")
    if raw is None:
        data = message.get("bytes") or b""
        if len(data) > max_bytes:
            raise ProtocolClose(CLOSE_TOO_LARGE, "message too large")
        try:
            raw = data.decode()
        except UnicodeDecodeError:
            raise ProtocolClose(CLOSE_MALFORMED, "messages are UTF-8 JSON") from None
    if len(raw) > max_bytes or len(raw.encode("utf-8", "surrogatepass")) > max_bytes:
        raise ProtocolClose(CLOSE_TOO_LARGE, "message too large")
    try:
        parsed = json.loads(raw)
    except (ValueError, RecursionError):  # ValueError: also integers past Python's digit limit
        raise ProtocolClose(CLOSE_MALFORMED, "messages must be JSON") from None
    if not isinstance(parsed, dict):
        raise ProtocolClose(CLOSE_MALFORMED, "messages must be JSON objects")
    problem = _value_problem(parsed, depth=0)
    if problem:
        raise ProtocolClose(CLOSE_MALFORMED, problem)
    return parsed


def _value_problem(value: Any, *, depth: int) -> str | None:
    """Why ``value`` cannot come from a well-behaved client, or None."""
    if depth > MAX_DEPTH:
        return "messages are flat JSON objects"
    if isinstance(value, str):
        return None if _is_valid_text(value) else "text must be valid Unicode"
    if isinstance(value, bool) or value is None or isinstance(value, float):
        return None
    if isinstance(value, int):
        return None if abs(value) <= MAX_SAFE_INTEGER else "integers must fit in a double"
    items = value.items() if isinstance(value, dict) else enumerate(value)
    for key, item in items:
        if isinstance(key, str) and not _is_valid_text(key):
            return "text must be valid Unicode"
        problem = _value_problem(item, depth=depth + 1)
        if problem:
            return problem
    return None


def _is_valid_text(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:  # a lone surrogate, e.g. from "\ud800" in the JSON
        return False
    return True


class MessageBudget:
    """A token bucket per connection: ``burst`` messages at once, ``per_second`` refill.

    A participant's page sends a decision per game and a ping now and then; bots a few
    decisions a second at full speed-up. A client past the budget is flooding: the
    connection closes with 4429 so it cannot keep the event loop from everyone else.
    """

    def __init__(self, *, per_second: float, burst: int, clock: Any = time.monotonic) -> None:
        self.per_second = per_second
        self.burst = float(burst)
        self.clock = clock
        self.tokens = float(burst)
        self.updated = clock()

    def spend(self) -> None:
        """Take one message from the budget; :class:`ProtocolClose` (4429) when it is empty."""
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.updated) * self.per_second)
        self.updated = now
        if self.tokens < 1.0:
            raise ProtocolClose(CLOSE_TOO_MANY, "too many messages")
        self.tokens -= 1.0
