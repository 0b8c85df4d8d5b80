"""Helpers of the jobs API tests: an admin's API token, polling a job, worker processes."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

from study.accounts import create_user
from study.tokens import create_api_token

ROOT = Path(__file__).resolve().parents[2]
GENERATION = re.compile(r"(\d+)/(\d+)")
TINY_RF = {"learner": "rf", "cv_folds": 3, "figures": False}


def api_token(sessions: sessionmaker[Session], role: str = "admin") -> dict[str, str]:
    """Authorization headers of a new user with ``role``."""
    with sessions() as session:
        user = create_user(
            session,
            email=f"{role}-{time.monotonic_ns()}@example.org",
            password="test account pass 16",
            role=role,
        )
        token = create_api_token(session, user=user, name="tests")
    return {"Authorization": f"Bearer {token}"}


def poll(
    client: TestClient,
    headers: dict[str, str],
    job_id: int,
    until: Callable[[dict[str, Any]], bool],
    *,
    timeout_s: float = 120.0,
    every_s: float = 0.02,
) -> list[dict[str, Any]]:
    """GET the job until ``until(job)``; every state seen, the last one satisfying it."""
    seen: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout_s
    while True:
        response = client.get(f"/api/jobs/{job_id}", headers=headers)
        assert response.status_code == 200, response.text
        seen.append(response.json())
        if until(seen[-1]):
            return seen
        assert time.monotonic() < deadline, f"job {job_id} never got there: {seen[-1]}"
        time.sleep(every_s)


def generation(job: dict[str, Any]) -> int:
    """The NEAT generation a job's message names (0 if none yet)."""
    match = GENERATION.search(job["message"] or "")
    return int(match[1]) if match else 0


def worker_process(env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    """``giveway worker`` in its own process, as on another machine, with this code."""
    command = shutil.which("giveway")
    argv = (
        [command, "worker"]
        if command
        else [sys.executable, "-c", "from server.cli import main; main()", "worker"]
    )
    full_env = {**os.environ, **env}
    full_env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return subprocess.Popen(
        argv,
        env=full_env,
        stdin=subprocess.DEVNULL,
        stdout=log.open("ab"),
        stderr=subprocess.STDOUT,
        cwd=ROOT,
    )


def stop(process: subprocess.Popen[bytes], timeout_s: float = 15.0) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def serve_process(
    env: dict[str, str], log: Path, timeout_s: float = 60.0
) -> subprocess.Popen[bytes]:
    """``giveway serve`` in its own process; returns once it answers ``/api/health``."""
    full_env = {**os.environ, **env, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-c", "from server.cli import main; main()", "serve"]
    with log.open("ab") as out:
        process = subprocess.Popen(argv, env=full_env, stdout=out, stderr=out, cwd=ROOT)
    url = f"http://127.0.0.1:{env['GIVEWAY_PORT']}/api/health"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, log.read_text()
        try:
            if httpx.get(url, timeout=1).status_code == 200:
                return process
        except httpx.TransportError:
            time.sleep(0.2)
    stop(process)
    raise AssertionError(f"giveway serve did not start:\n{log.read_text()}")


def parent_pid(pid: int) -> int | None:
    """The parent of process ``pid`` (Linux), None once it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return None if fields[0] == "Z" else int(fields[1])


def wait_gone(pid: int, timeout_s: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if parent_pid(pid) is None:
            return True
        time.sleep(0.1)
    return False
