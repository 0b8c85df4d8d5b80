"""Every HTTP response carries the security headers; the pages need no inline script."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from server.security_headers import PAGE_POLICY
from server.settings import STATIC_DIR

PATHS = [
    "/",
    "/login",
    "/admin",
    "/api/health",
    "/api/studies",
    "/static/js/index.js",
    "/p/no-such-token",
    "/api/participant/no-such-token",
    "/no/such/page",
]


@pytest.mark.parametrize("path", PATHS)
def test_every_response_has_the_security_headers(client: TestClient, path: str) -> None:
    response = client.get(path, follow_redirects=False)
    assert response.headers["x-frame-options"] == "DENY"
    assert response.headers["x-content-type-options"] == "nosniff"
    assert response.headers["referrer-policy"] == "no-referrer"
    policy = response.headers["content-security-policy"]
    assert policy == PAGE_POLICY
    assert "unsafe-inline" not in policy and "frame-ancestors 'none'" in policy


def test_the_api_docs_get_their_own_policy(client: TestClient) -> None:
    response = client.get("/api/docs")
    assert response.status_code == 200
    assert "cdn.jsdelivr.net" in response.headers["content-security-policy"]
    assert response.headers["x-frame-options"] == "DENY"


@pytest.mark.parametrize("page", sorted(p.name for p in STATIC_DIR.glob("*.html")))
def test_no_page_has_inline_script_or_style(page: str) -> None:
    html = (STATIC_DIR / page).read_text()
    scripts = re.findall(r"<script\b([^>]*)>", html)
    assert scripts and all("src=" in attributes for attributes in scripts)
    assert not re.search(r"\son[a-z]+\s*=", html), "inline event handler"
    assert not re.search(r"\sstyle\s*=", html), "inline style attribute"
    assert "<style" not in html
