"""Schemathesis over the OpenAPI schema, signed in as an admin: no 5xx, no schema violation.

Bounded for CI: at most ``MAX_EXAMPLES`` generated requests per operation, on SQLite.
The app is started (its lifespan migrates) by a ``TestClient`` for the whole module and
schemathesis calls it in process through its ASGI transport.

Each operation's cases come from schemathesis's public ``APIOperation.as_strategy()``
driven by Hypothesis's ``@given``, one pytest subtest per operation: nothing here rests on
schemathesis's pytest plugin, which reads pytest internals and broke with pytest 9.2.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.core.result import Ok
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
)

import study
from server.app import create_app
from server.settings import Settings
from study.accounts import create_user
from study.tokens import create_api_token, user_for_api_token

pytestmark = pytest.mark.slow

MAX_EXAMPLES = 20
CHECKS = [not_a_server_error, response_schema_conformance, content_type_conformance]


class Admin:
    """An admin's bearer header, renewed when a generated request revokes the token."""

    def __init__(self, client: TestClient) -> None:
        self.sessions = client.app.state.session_factory  # type: ignore[attr-defined]
        with self.sessions() as session:
            self.user = create_user(
                session, email="fuzz@example.org", password="fuzzing the schema 16", role="admin"
            )
        self.token = ""
        self.renew()

    def renew(self) -> None:
        with self.sessions() as session:
            self.token = create_api_token(session, user=self.user, name="fuzz")

    def headers(self) -> dict[str, str]:
        with self.sessions() as session:
            if user_for_api_token(session, token=self.token) is None:
                self.renew()
        return {"Authorization": f"Bearer {self.token}"}


@pytest.fixture(scope="module")
def started(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, Admin]]:
    root: Path = tmp_path_factory.mktemp("fuzz")
    settings = Settings(
        data_dir=root / "data", database_url=f"sqlite:///{root / 'g.sqlite3'}",
        embedded_worker=False,
    )  # fmt: skip
    app = create_app(settings)
    with TestClient(app) as client:
        admin = Admin(client)
        with admin.sessions() as session:
            made = study.create_study(
                session, name="fuzz", scenarios=["a"], practice=False,
                crowd_overrides={"*": {"crowd_size": 4, "time_limit_s": 5.0}},
            )  # fmt: skip
            study.create_participants(session, study_id=made.id, n=2)
        yield app, admin


def test_no_server_error_and_no_schema_violation(
    started: tuple[Any, Admin], subtests: pytest.Subtests
) -> None:
    app, admin = started
    schema = schemathesis.openapi.from_asgi("/api/openapi.json", app)
    operations = []
    for result in schema.get_all_operations():
        assert isinstance(result, Ok), f"an operation the schema cannot describe: {result!r}"
        operations.append(result.ok())
    assert len(operations) >= 30, "the schema lost most of its operations"
    for operation in operations:
        with subtests.test(operation=operation.label):
            fuzz_operation(operation, admin)


def fuzz_operation(operation: Any, admin: Admin) -> None:
    """Up to ``MAX_EXAMPLES`` generated requests of one operation, each call validated."""

    @given(case=operation.as_strategy())
    @settings(
        max_examples=MAX_EXAMPLES,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
        database=None,
    )
    def call(case: Any) -> None:
        case.call_and_validate(headers=admin.headers(), checks=CHECKS)

    call()
