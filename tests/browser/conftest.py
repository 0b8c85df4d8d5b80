"""Browser fixtures: Debian's Chromium driven by Playwright (sync API)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tests.live_server import free_port, serving
from tests.server.databases import BACKENDS, fresh_database

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture
def browser(chromium_path: str) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
        try:
            yield instance
        finally:
            instance.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1200, "height": 1000})
    tab = context.new_page()
    try:
        yield tab
    finally:
        context.close()


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    with fresh_database(request, tmp_path) as url:
        yield url


@dataclass
class LiveServer:
    url: str
    app: Any

    @property
    def sessions(self) -> Any:
        return self.app.state.session_factory


@pytest.fixture
def live_server(database_url: str, tmp_path: Path) -> Iterator[LiveServer]:
    """The real app under uvicorn on a free loopback port, in a background thread."""
    from server.app import create_app
    from server.settings import Settings

    port = free_port()
    settings = Settings(data_dir=tmp_path / "data", database_url=database_url, port=port)
    app = create_app(settings)
    with serving(app, port):
        yield LiveServer(url=f"http://127.0.0.1:{port}", app=app)
