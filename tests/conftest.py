"""Shared test helpers: service availability checks that fail (not skip) in CI."""

from __future__ import annotations

import os
import shutil
import socket

import pytest

CHROMIUM = "/usr/bin/chromium"
# Starlette's TestClient sends "Host: testserver"; the app serves only allowed hosts.
os.environ.setdefault("GIVEWAY_ALLOWED_HOSTS", "127.0.0.1,localhost,testserver")
REQUIRE_SERVICES = os.environ.get("GIVEWAY_REQUIRE_SERVICES") == "1"


def _port_open(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def require(available: bool, reason: str) -> None:
    """Skip with ``reason`` on a user's machine; fail in CI, where nothing may skip."""
    if available:
        return
    if REQUIRE_SERVICES:
        pytest.fail(f"required in CI: {reason}")
    pytest.skip(reason)


@pytest.fixture
def chromium_path() -> str:
    require(shutil.which(CHROMIUM) is not None, f"Debian's chromium is not installed at {CHROMIUM}")
    return CHROMIUM


@pytest.fixture
def postgres_url() -> str:
    require(_port_open("127.0.0.1", 5432), "PostgreSQL is not running on 127.0.0.1:5432")
    return os.environ.get(
        "GIVEWAY_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
    )


@pytest.fixture
def redis_url() -> str:
    require(_port_open("127.0.0.1", 6379), "Redis is not running on 127.0.0.1:6379")
    return os.environ.get("GIVEWAY_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")
