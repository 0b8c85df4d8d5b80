"""The study services' errors as HTTP answers, in one place for the experimenters' routes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from fastapi import HTTPException
from pydantic import BaseModel

from study.accounts import AccountExists, Forbidden, InvalidAccount
from study.errors import InvalidStudy, NotFound, StudyClosed
from study.open_links import LabelInUse
from study.participants import StudyFull


def error_detail(code: str, message: str) -> dict[str, str]:
    """The body of every API error: ``{"code": …, "message": …}``."""
    return {"code": code, "message": message}


# Most specific first: InvalidAccount is a ValueError too.
_STATUS: list[tuple[type[Exception], int, str]] = [
    (NotFound, 404, "not_found"),
    (InvalidAccount, 422, "invalid_account"),
    (InvalidStudy, 422, "invalid_study"),
    (AccountExists, 409, "exists"),
    (StudyFull, 409, "study_full"),
    (StudyClosed, 409, "study_closed"),
    (LabelInUse, 409, "label_in_use"),
    (Forbidden, 403, "forbidden"),
]


@contextmanager
def answer_errors() -> Iterator[None]:
    """Turn the services' errors raised inside the block into 404 / 409 / 422 / 403."""
    try:
        yield
    except tuple(kind for kind, _, _ in _STATUS) as error:
        for kind, status, code in _STATUS:
            if isinstance(error, kind):
                raise HTTPException(status, error_detail(code, str(error))) from None
        raise


class ErrorDetail(BaseModel):
    code: str
    message: str


class ErrorBody(BaseModel):
    """What every error of the API answers: ``{code, message}`` (a bare text from FastAPI
    itself, e.g. for a body that is not JSON)."""

    detail: ErrorDetail | str


class InvalidBody(BaseModel):
    """A 422: FastAPI's list of validation errors, or a service's ``{code, message}``."""

    detail: list[dict[str, Any]] | ErrorDetail | str


# Documented on every API router, so the schema tells what the errors look like.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    **{
        status: {"model": ErrorBody, "description": text}
        for status, text in (
            (400, "malformed request"),
            (401, "not signed in"),
            (403, "not allowed"),
            (404, "not found"),
            (409, "conflict with the current state"),
            (429, "too many attempts"),
            (503, "a service is unavailable"),
        )
    },
    422: {"model": InvalidBody, "description": "invalid input"},
}
