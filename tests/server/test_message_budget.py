"""One flooding socket is closed (4429) and another client's requests keep their latency.

The real app under uvicorn on a loopback port: a participant's socket sends pings as fast
as it can; meanwhile another client times ``/api/health``. The figures (p50/p99 against a
baseline measured first, in the same test) are printed for docs and the issue notes; the
assertions are the close code, every request answered, and a generous latency ratio.
"""

from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

import study
from server.app import create_app
from server.protocol import CLOSE_TOO_MANY, MessageBudget, ProtocolClose
from server.settings import Settings
from tests.live_server import free_port, serving

HEALTH_REQUESTS = 300
PING = '{"type":"ping"}'


def test_the_budget_refills_at_its_rate() -> None:
    now = [0.0]
    budget = MessageBudget(per_second=10.0, burst=3, clock=lambda: now[0])
    for _ in range(3):
        budget.spend()
    with pytest.raises(ProtocolClose) as closed:
        budget.spend()
    assert closed.value.code == CLOSE_TOO_MANY
    now[0] = 0.25  # 2.5 messages' worth of refill
    budget.spend()
    budget.spend()
    with pytest.raises(ProtocolClose):
        budget.spend()


@pytest.fixture
def live_url(tmp_path: Path) -> Iterator[tuple[str, Any]]:
    port = free_port()
    settings = Settings(
        data_dir=tmp_path / "data", database_url=f"sqlite:///{tmp_path / 'db.sqlite3'}", port=port
    )
    app = create_app(settings)
    with serving(app, port):
        yield f"127.0.0.1:{port}", app


def participant_token(app: Any) -> str:
    with app.state.session_factory() as session:
        made = study.create_study(
            session, name="flood", scenarios=["a"], practice=False, consent_text="ok",
            crowd_overrides={"*": {"crowd_size": 2, "time_limit_s": 600.0}},
        )  # fmt: skip
        [(participant, token)] = study.create_participants(session, study_id=made.id, n=1)
        study.record_consent(session, participant_id=participant.id)
    return token


def health_latencies_ms(address: str) -> list[float]:
    times = []
    with httpx.Client(base_url=f"http://{address}", timeout=30) as client:
        for _ in range(HEALTH_REQUESTS):
            started = time.perf_counter()
            assert client.get("/api/health").status_code == 200
            times.append(1000 * (time.perf_counter() - started))
    return times


def flood(address: str, token: str, stop: threading.Event, codes: list[int]) -> None:
    """Connect, ping as fast as possible until closed; again, until ``stop``."""
    while not stop.is_set():
        with connect(f"ws://{address}/ws/run/{token}", max_size=None, max_queue=None) as ws:
            ws.recv(timeout=60)  # the "map": the run loop is reading messages now
            try:
                while not stop.is_set():
                    ws.send(PING)
            except ConnectionClosed:
                pass
            if ws.protocol.close_rcvd is not None:
                codes.append(ws.protocol.close_rcvd.code)


def quantiles(times: list[float]) -> tuple[float, float]:
    cuts = statistics.quantiles(times, n=100)
    return statistics.median(times), cuts[98]


def test_a_flooding_socket_is_closed_and_others_are_served(live_url: tuple[str, Any]) -> None:
    address, app = live_url
    token = participant_token(app)
    health_latencies_ms(address)  # warm up connections and the first World
    base_p50, base_p99 = quantiles(health_latencies_ms(address))
    stop = threading.Event()
    codes: list[int] = []
    flooder = threading.Thread(target=flood, args=(address, token, stop, codes), daemon=True)
    flooder.start()
    try:
        deadline = time.monotonic() + 60
        while not codes and time.monotonic() < deadline:  # the first socket flooded and closed
            time.sleep(0.01)
        flood_p50, flood_p99 = quantiles(health_latencies_ms(address))
    finally:
        stop.set()
        flooder.join(timeout=30)
    print(
        f"\n/api/health while one client floods: p50 {flood_p50:.1f} ms, p99 {flood_p99:.1f} ms"
        f" (baseline p50 {base_p50:.1f} ms, p99 {base_p99:.1f} ms;"
        f" ratio p50 {flood_p50 / base_p50:.2f}, p99 {flood_p99 / base_p99:.2f});"
        f" flooding connections closed: {len(codes)}"
    )
    assert codes and set(codes) == {CLOSE_TOO_MANY}, codes
    # Generous: the machine is shared; unbudgeted, p99 went from 12 ms to 2 s (170x).
    assert flood_p50 <= 10 * base_p50 + 20, (flood_p50, base_p50)
