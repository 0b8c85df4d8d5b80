"""Refuse JSON bodies whose text is not valid Unicode (a lone surrogate such as ``"\\ud800"``).

JSON may spell a lone surrogate as an escape and Python decodes it into a ``str`` that
cannot be encoded again: hashing a password, writing a name to the database or a CSV
would raise (a 500). This middleware answers such a request with a 422 before any route
sees it, for every route at once.
"""

from __future__ import annotations

import json

from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

INVALID_TEXT = {
    "detail": [
        {
            "type": "invalid_text",
            "loc": ["body"],
            "msg": "text must be valid Unicode (no lone surrogates such as \\ud800)",
        }
    ]
}


def has_invalid_text(body: bytes) -> bool:
    """Whether the JSON ``body`` holds a string (or key) with a lone surrogate."""
    if b"\\u" not in body:  # a surrogate can only arrive as an escape (raw bytes are not UTF-8)
        return False
    try:
        parsed = json.loads(body)
    except (ValueError, RecursionError):
        return False  # not JSON: the route's own validation answers
    try:
        json.dumps(parsed, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


class ValidText:
    """ASGI middleware: 422 for a JSON request body with invalid Unicode text."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        messages: list[Message] = []
        body = b""
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break
            body += message.get("body", b"")
            if not message.get("more_body", False):
                break
        if has_invalid_text(body):
            await JSONResponse(INVALID_TEXT, status_code=422)(scope, receive, send)
            return

        async def replay() -> Message:
            return messages.pop(0) if messages else await receive()

        await self.app(scope, replay, send)
