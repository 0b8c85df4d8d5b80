"""The built wheel works on its own: installed in a fresh venv, ``giveway serve`` serves
every page and every static file.

The wheel is built from a copy of the checkout (no stale ``build/`` leaks into it). The
venv sees this interpreter's site-packages through a plain path line in a ``.pth`` file,
so the dependencies are not downloaded again, while the checkout's editable install
(a meta-path finder that a ``.pth`` *import* line would set up) stays out: the test checks
that ``server`` is imported from the venv.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import httpx
import pytest

from tests.deploy.processes import ServeProcess

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SKIP = shutil.ignore_patterns(
    ".git", "build", "dist", "data", "artifacts", "*.egg-info", "__pycache__", ".*_cache",
    ".hypothesis", ".venv", "*.sqlite3",
)  # fmt: skip
PAGES = ["/", "/login", "/admin", "/api/health", "/api/docs", "/api/openapi.json"]


def build_wheel(tmp: Path) -> Path:
    source = tmp / "src"
    shutil.copytree(ROOT, source, ignore=SKIP)
    dist = tmp / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(source)],
        check=True,
    )
    (wheel,) = dist.glob("giveway-*.whl")
    return wheel


def fresh_venv(tmp: Path, wheel: Path) -> Path:
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    # A bare path line: the dependencies are importable, their .pth hooks are not run.
    (Path(site) / "giveway-test-deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        check=True,
    )
    return venv


def test_wheel_carries_static_migrations_and_data(tmp_path: Path) -> None:
    wheel = build_wheel(tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    for part in ("static", "migrations", "sim/maps", "sim/scenarios"):
        tracked = subprocess.run(
            ["git", "ls-files", part], cwd=ROOT, check=True, capture_output=True, text=True
        ).stdout.split()
        assert tracked, part
        for path in tracked:
            inside = "server/" + path if path.startswith("static/") else path
            if path.endswith((".pyc", ".gitkeep")):
                continue
            assert inside in names, f"{path} is not in the wheel as {inside}"

    venv = fresh_venv(tmp_path, wheel)
    python = venv / "bin" / "python"
    where = subprocess.run(
        [str(python), "-c", "import server, sim; print(server.__file__); print(sim.__file__)"],
        check=True, capture_output=True, text=True, cwd=tmp_path,
    ).stdout.split()  # fmt: skip
    assert all(path.startswith(str(venv)) for path in where), where

    data = tmp_path / "data"
    env = {
        key: value
        for key, value in os.environ.items()
        if not key.startswith("GIVEWAY_") and key != "PYTHONPATH"
    }
    env.update(GIVEWAY_DATA_DIR=str(data), GIVEWAY_SNAPSHOT_HZ="10")
    giveway = str(venv / "bin" / "giveway")
    created = subprocess.run(
        [giveway, "study", "create", "--name", "wheel", "--scenarios", "a",
         "--runs-per-scenario", "1", "--links", "1"],
        check=True, capture_output=True, text=True, env=env, cwd=tmp_path,
    )  # fmt: skip
    token = re.search(r"/p/([A-Za-z0-9_-]+)", created.stdout + created.stderr)
    assert token is not None, created.stdout + created.stderr
    server = ServeProcess(env, tmp_path / "serve.log", command=[giveway, "serve"])
    server.start()
    try:
        served = fetch_everything(server.url, token.group(1), venv)
    finally:
        server.stop()
    assert served >= len(PAGES) + 10


def fetch_everything(url: str, token: str, venv: Path) -> int:
    """Every page, then every file of the installed static directory: all 200."""
    served = 0
    with httpx.Client(base_url=url, timeout=10) as client:
        for page in [*PAGES, f"/p/{token}", f"/api/participant/{token}"]:
            reply = client.get(page)
            assert reply.status_code == 200, (page, reply.status_code, reply.text[:200])
            served += 1
            for ref in re.findall(r'(?:src|href)="(/static/[^"]+)"', reply.text):
                assert client.get(ref).status_code == 200, (page, ref)
        (static,) = venv.glob("lib/python*/site-packages/server/static")
        for path in sorted(p for p in static.rglob("*") if p.is_file()):
            relative = path.relative_to(static).as_posix()
            reply = client.get(f"/static/{relative}")
            assert reply.status_code == 200, relative
            assert reply.content == path.read_bytes(), relative
            served += 1
    return served
