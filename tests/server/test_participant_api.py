"""The participant REST API: state, consent, and bad tokens (never a 500)."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient


def test_state_walks_through_consent(client: TestClient, make_study: Any) -> None:
    links = make_study(practice=True, scenarios=("a", "d"))
    token = links.tokens[0]
    state = client.get(f"/api/participant/{token}").json()
    assert state["consent_given"] is False
    assert state["study"]["consent_text"] == "You agree."
    assert state["study"]["condition"] == "human"
    assert [(r["scenario"], r["practice"]) for r in state["runs"]] == [
        ("a", True),
        ("a", False),
        ("d", False),
    ]
    assert state["progress"] == {"done": 0, "total": 3}
    assert state["current_run"]["index"] == 0 and state["current_run"]["practice"] is True
    assert state["completed"] is False and state["completion_code"] is None

    consented = client.post(f"/api/participant/{token}/consent").json()
    assert consented["consent_given"] is True
    again = client.post(f"/api/participant/{token}/consent")  # idempotent
    assert again.status_code == 200 and again.json() == consented


def test_page_is_served_for_any_token(client: TestClient) -> None:
    page = client.get("/p/whatever")
    assert page.status_code == 200 and "Give way (C) or keep going (D)?" in page.text
    assert client.get("/").status_code == 200
    assert client.get("/static/js/canvas.js").status_code == 200


@pytest.mark.parametrize(
    ("token", "status", "code"),
    [
        ("short", 400, "malformed_token"),
        ("x" * 129, 400, "malformed_token"),
        ("has spaces in it but long", 400, "malformed_token"),
        ("%27%20OR%201%3D1%20--%20%20%20%20%20", 400, "malformed_token"),
        ("A" * 32, 404, "unknown_token"),
    ],
)
def test_bad_tokens_get_clear_errors(
    client: TestClient, make_study: Any, token: str, status: int, code: str
) -> None:
    make_study()
    for method, path in (("GET", ""), ("POST", "/consent")):
        response = client.request(method, f"/api/participant/{token}{path}")
        assert response.status_code == status, response.text
        assert response.json()["detail"]["code"] == code


def test_unknown_token_changes_nothing(client: TestClient, make_study: Any) -> None:
    links = make_study()
    client.post(f"/api/participant/{'B' * 32}/consent")
    assert client.get(f"/api/participant/{links.tokens[0]}").json()["consent_given"] is False
