"""A study's online-panel settings: where the panel's participant id comes from, where a
finished (or leaving) participant is sent, and when an unanswered prompt earns a reminder.

- ``panel_param``: the open link's URL parameter carrying the panel's participant id
  (``PROLIFIC_PID`` on Prolific, ``workerId`` on MTurk, ``id`` on SONA; default ``label``).
  The id becomes the participant's label (``study.open_links``).
- ``completion_url``: a URL template with ``{code}`` and/or ``{label}``; a participant who
  finishes is sent there with their completion code and their label (the panel's id)
  filled in, URL-encoded (SONA credits by the id, Prolific by a code).  None: the code is
  only shown.
- ``return_url``: where a participant who declines consent or quits is sent.  None: the
  page only says they may close it.
- ``idle_reminder_s``: seconds a prompt may wait before the page shows a gentle reminder
  (0: never).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from urllib.parse import quote, urlsplit

from study.errors import InvalidStudy

__all__ = [
    "CODE_PLACEHOLDER",
    "LABEL_PLACEHOLDER",
    "DEFAULT_IDLE_REMINDER_S",
    "DEFAULT_PANEL_PARAM",
    "MAX_IDLE_REMINDER_S",
    "MAX_PANEL_URL_LENGTH",
    "PanelSettings",
    "checked_panel_settings",
    "completion_link",
]

DEFAULT_PANEL_PARAM = "label"
DEFAULT_IDLE_REMINDER_S = 30
MAX_IDLE_REMINDER_S = 3600
MAX_PANEL_URL_LENGTH = 2000  # studies.completion_url / return_url's size
CODE_PLACEHOLDER = "{code}"
LABEL_PLACEHOLDER = "{label}"
_PARAM = re.compile(r"[A-Za-z0-9_.\-]{1,64}")


@dataclass(frozen=True)
class PanelSettings:
    panel_param: str
    completion_url: str | None
    return_url: str | None
    idle_reminder_s: int


def checked_panel_settings(
    panel_param: str, completion_url: str | None, return_url: str | None, idle_reminder_s: int
) -> PanelSettings:
    """The settings as stored, or :class:`InvalidStudy` saying what is wrong.

    Empty URLs mean "none".  URLs must be absolute http(s); ``completion_url`` must hold
    ``{code}`` or ``{label}`` (each at most once): a panel cannot credit a participant
    without one of them.
    """
    param = panel_param.strip()
    if not _PARAM.fullmatch(param):
        raise InvalidStudy(
            "panel_param must be 1-64 letters, digits, '_', '.' or '-' (e.g. PROLIFIC_PID), "
            f"got {panel_param!r}"
        )
    completion = _checked_url("completion_url", completion_url)
    if completion is not None:
        counts = (completion.count(CODE_PLACEHOLDER), completion.count(LABEL_PLACEHOLDER))
        if max(counts) > 1 or sum(counts) == 0:
            raise InvalidStudy("completion_url must contain {code} or {label}, each at most once")
    back = _checked_url("return_url", return_url)
    if isinstance(idle_reminder_s, bool) or not 0 <= idle_reminder_s <= MAX_IDLE_REMINDER_S:
        raise InvalidStudy(
            f"idle_reminder_s must be 0 (never) to {MAX_IDLE_REMINDER_S}, got {idle_reminder_s!r}"
        )
    return PanelSettings(param, completion, back, int(idle_reminder_s))


def completion_link(template: str | None, code: str | None, label: str | None = None) -> str | None:
    """``template`` with the URL-encoded ``code`` and ``label`` filled in.

    None without a template or a code (not finished yet).
    """
    if not template or not code:
        return None
    filled = template.replace(CODE_PLACEHOLDER, quote(code, safe=""))
    return filled.replace(LABEL_PLACEHOLDER, quote(label or "", safe=""))


def _checked_url(name: str, url: str | None) -> str | None:
    if url is None or not url.strip():
        return None
    url = url.strip()
    if len(url) > MAX_PANEL_URL_LENGTH:
        raise InvalidStudy(f"{name} has at most {MAX_PANEL_URL_LENGTH} characters")
    if any(ch.isspace() or ord(ch) < 32 or ord(ch) == 127 for ch in url):
        raise InvalidStudy(f"{name} must not contain spaces or control characters")
    try:
        parts = urlsplit(url.replace(CODE_PLACEHOLDER, "CODE").replace(LABEL_PLACEHOLDER, "ID"))
        scheme, host = parts.scheme, parts.hostname
    except ValueError:  # e.g. an unclosed "[" of an IPv6 host
        scheme, host = "", None
    if scheme not in ("http", "https") or not host:
        raise InvalidStudy(f"{name} must be an absolute http(s) URL, got {url!r}")
    return url
