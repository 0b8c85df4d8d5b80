"""One run socket flooding pings: another client's /api/health latency, with and without
the per-connection message budget (docs/server.md, "Security rules").

Starts ``giveway serve`` (one worker, temporary SQLite) twice: once with the budget off
(``GIVEWAY_WS_MESSAGE_BURST`` 10^9), once with the defaults. Each time it times
``/api/health`` from this process (the baseline), then again while a flooder in its own
process sends pings on one participant's socket as fast as it can (and reconnects each
time it is cut off). Prints p50/p99 and their ratios to the baseline of the same server.
It reports; it does not assert.

    python bench/socket_flood.py
    python bench/socket_flood.py --requests 1000
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PING = '{"type":"ping"}'
BATCH = 1000  # pings sent between two looks at the socket's incoming side


async def flood(url: str) -> None:
    """The flooder process: ping until cut off, print each close, reconnect; until killed."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    while True:
        try:
            async with connect(url, max_size=None, max_queue=None) as ws:
                await ws.recv()  # the "map": the run loop reads messages from now on
                print("flooding", flush=True)
                while True:
                    for _ in range(BATCH):
                        await ws.send(PING)
                    await asyncio.sleep(0)  # lets the client see a close frame
        except ConnectionClosed as closed:
            print("closed", closed.rcvd.code if closed.rcvd else None, flush=True)


def latencies_ms(base: str, n: int) -> tuple[float, float]:
    times = []
    with httpx.Client(base_url=base, timeout=60) as client:
        for _ in range(n):
            started = time.perf_counter()
            assert client.get("/api/health").status_code == 200
            times.append(1000 * (time.perf_counter() - started))
    return statistics.median(times), statistics.quantiles(times, n=100)[98]


def consented_token(database: str) -> str:
    import study

    engine = study.make_engine(database)
    try:
        with study.make_session_factory(engine)() as session:
            made = study.create_study(
                session, name="flood", scenarios=["a"], practice=False, consent_text="ok",
                crowd_overrides={"*": {"crowd_size": 2, "time_limit_s": 600.0}},
            )  # fmt: skip
            [(person, token)] = study.create_participants(session, study_id=made.id, n=1)
            study.record_consent(session, participant_id=person.id)
            return token
    finally:
        engine.dispose()


def measure(budgeted: bool, requests: int) -> None:
    from tests.server.job_helpers import free_port, serve_process, stop

    tmp = Path(tempfile.mkdtemp(prefix="giveway-flood-"))
    port = free_port()
    database = f"sqlite:///{tmp / 'giveway.sqlite3'}"
    env = {"GIVEWAY_PORT": str(port), "GIVEWAY_DATABASE_URL": database,
           "GIVEWAY_DATA_DIR": str(tmp), "GIVEWAY_EMBEDDED_WORKER": "false",
           "GIVEWAY_WORKERS": "1"}  # fmt: skip
    if not budgeted:
        env.update(GIVEWAY_WS_MESSAGES_PER_S="1e9", GIVEWAY_WS_MESSAGE_BURST="1000000000")
    server = serve_process(env, tmp / "serve.log")
    try:
        token = consented_token(database)
        base = f"http://127.0.0.1:{port}"
        latencies_ms(base, 100)  # warm up
        base_p50, base_p99 = latencies_ms(base, requests)
        log = tmp / "flooder.log"
        with log.open("w") as out:
            url = f"ws://127.0.0.1:{port}/ws/run/{token}"
            flooder = subprocess.Popen(
                [sys.executable, __file__, "--flooder", url], stdout=out, stderr=out
            )
            deadline = time.monotonic() + 90
            while "flooding" not in log.read_text() and time.monotonic() < deadline:
                time.sleep(0.1)
            p50, p99 = latencies_ms(base, requests)
            flooder.kill()
            flooder.wait()
        closes = [
            line.split()[1] for line in log.read_text().splitlines() if line.startswith("closed")
        ]
        label = "with the budget" if budgeted else "without budget"
        print(
            f"{label}: /api/health baseline p50 {base_p50:.1f} ms, p99 {base_p99:.1f} ms; "
            f"while one socket floods p50 {p50:.1f} ms, p99 {p99:.1f} ms "
            f"(x{p50 / base_p50:.1f}, x{p99 / base_p99:.1f}); flooder cut off {len(closes)} "
            f"times, codes {sorted(set(closes))}",
            flush=True,
        )
    finally:
        stop(server)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--requests", type=int, default=400, help="health requests per phase")
    parser.add_argument("--flooder", metavar="URL", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.flooder:
        asyncio.run(flood(args.flooder))
        return
    print(f"load average {os.getloadavg()[0]:.2f} at the start", flush=True)
    measure(budgeted=False, requests=args.requests)
    measure(budgeted=True, requests=args.requests)
    print(f"load average {os.getloadavg()[0]:.2f} at the end", flush=True)


if __name__ == "__main__":
    main()
