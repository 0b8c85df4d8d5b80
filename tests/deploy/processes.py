"""Real ``giveway serve`` processes for the deployment tests (wheel, leases, nginx).

Ports come from this work's range (18200-18299) so parallel test runs and other helpers'
servers do not collide; a port is probed free before it is handed out.
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import httpx

PORTS = range(18200, 18300)
START_TIMEOUT_S = 90.0
SERVE = [sys.executable, "-c", "from server.cli import main; main()", "serve"]


def free_port() -> int:
    """A port of this work's range that nothing listens on now."""
    candidates = list(PORTS)
    random.shuffle(candidates)
    for port in candidates:
        with socket.socket() as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError("no free port in 18200-18299")


class ServeProcess:
    """One ``giveway serve`` subprocess; ``start``/``kill``/``stop`` as often as needed."""

    def __init__(
        self, env: dict[str, str], log: Path, command: Sequence[str] = SERVE, port: int = 0
    ) -> None:
        self.port = port or free_port()
        self.env = {**env, "GIVEWAY_PORT": str(self.port)}
        self.log = log
        self.command = list(command)
        self.url = f"http://127.0.0.1:{self.port}"
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> ServeProcess:
        with self.log.open("ab") as out:
            self.process = subprocess.Popen(
                self.command, env=self.env, stdout=out, stderr=out, start_new_session=True
            )
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise AssertionError(f"server exited:\n{self.log.read_text()}")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                time.sleep(0.2)
        self.stop()
        raise AssertionError(f"server did not start:\n{self.log.read_text()}")

    @property
    def pid(self) -> int:
        assert self.process is not None
        return self.process.pid

    def kill(self) -> None:
        """SIGKILL the whole process group (serve, its workers and its job consumer)."""
        if self.process is None:
            return
        with contextlib.suppress(ProcessLookupError):  # the whole group is gone already
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=10)
        self.process = None

    def stop(self) -> None:
        if self.process is None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=10)
        self.process = None
