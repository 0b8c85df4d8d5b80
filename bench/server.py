"""Load on the live server: N concurrent bot participants over loopback.

Starts ``giveway serve`` as a subprocess (temporary data directory, SQLite), creates a
one-run study with N bot participants, and lets them all play at once through the real
HTTP + WebSocket path at real-time speed. Prints each session's frame rate and decision
round trip (decision sent -> ack received, i.e. including the database commit), then the
totals, against a baseline of one session alone measured in the same run.

    python bench/server.py                      # 50 sessions at 20 Hz, 30 s runs
    python bench/server.py --sessions 10 --hz 25 --seconds 20 --crowd 30
    python bench/server.py --neat-job           # the same while a NEAT train job runs

Target on the 2-core development machine: 50 sessions holding 20 Hz with p99 ack < 50 ms.
It reports; it does not assert.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Named like the package it measures: keep bench/ off the import path (bench/sim.py too).
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import httpx  # noqa: E402

import study  # noqa: E402
from server.bot_client import BotParticipant, BotStats  # noqa: E402
from sim.operators import bot_operator  # noqa: E402

SERVE = [sys.executable, "-c", "from server.cli import main; main()", "serve"]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1)))]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def make_tokens(url: str, n: int, args: argparse.Namespace) -> list[str]:
    study.upgrade(url)
    engine = study.make_engine(url)
    overrides = {"*": {"crowd_size": args.crowd, "time_limit_s": args.seconds}}
    try:
        with study.make_session_factory(engine)() as session:
            created = study.create_study(
                session,
                name=f"bench {n}",
                scenarios=[args.scenario],
                practice=False,
                crowd_overrides=overrides,
            )
            labels = [f"bot-bench-{n}-{i}" for i in range(n)]
            people = study.create_participants(
                session, study_id=created.id, n=n, external_labels=labels, is_bot=True
            )
            return [token for _, token in people]
    finally:
        engine.dispose()


def admin_token(url: str) -> str:
    """An admin account and API token in the bench's database, for the jobs API."""
    from study.accounts import create_user
    from study.tokens import create_api_token

    engine = study.make_engine(url)
    try:
        with study.make_session_factory(engine)() as session:
            user = create_user(
                session, email="bench@giveway.test", password=os.urandom(12).hex(), role="admin"
            )
            return create_api_token(session, user=user, name="bench")
    finally:
        engine.dispose()


def start_neat_job(base_url: str, token: str, scenario: str) -> int:
    """A NEAT train job (paper population, effectively endless) on the warm-up decisions."""
    params = {
        "learner": "neat",
        "regime": "simplification",
        "population": 500,
        "generations": 1_000_000,
        "train_scenarios": [scenario],
        "test_fraction": 0.0,
        "figures": False,
        "dataset": {"study_id": 1},
    }
    headers = {"Authorization": f"Bearer {token}"}
    reply = httpx.post(
        f"{base_url}/api/jobs",
        json={"kind": "train", "params": params},
        headers=headers,
        timeout=10,
    )
    reply.raise_for_status()
    job_id = int(reply.json()["id"])
    deadline = time.monotonic() + 60
    while job_state(base_url, token, job_id)["status"] != "running":
        if time.monotonic() > deadline:
            raise SystemExit("the NEAT job did not start within 60 s")
        time.sleep(0.5)
    return job_id


def job_state(base_url: str, token: str, job_id: int) -> dict[str, object]:
    reply = httpx.get(
        f"{base_url}/api/jobs/{job_id}", headers={"Authorization": f"Bearer {token}"}, timeout=10
    )
    reply.raise_for_status()
    state: dict[str, object] = reply.json()
    return state


async def play(
    base_url: str, tokens: list[str], operator: str, speed: float = 1.0
) -> tuple[list[BotStats], float]:
    bots = [
        BotParticipant(base_url, token, bot_operator(operator, seed=i), speed=speed)
        for i, token in enumerate(tokens)
    ]
    started = time.perf_counter()
    stats = await asyncio.gather(*(bot.play() for bot in bots))
    return list(stats), time.perf_counter() - started


def report(label: str, stats: list[BotStats], wall_s: float, hz: float, verbose: bool) -> float:
    rates = [s.frame_rate for s in stats]
    acks = [ms for s in stats for ms in s.ack_ms]
    if verbose:
        for i, s in enumerate(stats):
            p50, p99 = percentile(s.ack_ms, 50), percentile(s.ack_ms, 99)
            print(
                f"  session {i:3d}: {s.frame_rate:5.1f} frames/s, {s.decisions:3d} decisions, "
                f"ack p50 {p50:6.1f} ms  p99 {p99:6.1f} ms"
            )
    print(
        f"{label}: {len(stats)} sessions in {wall_s:.1f} s | frame rate min "
        f"{min(rates):.1f} / median {statistics.median(rates):.1f} / target {hz:g} Hz | "
        f"{len(acks)} decisions, ack p50 {percentile(acks, 50):.1f} ms, "
        f"p99 {percentile(acks, 99):.1f} ms, max {max(acks, default=float('nan')):.1f} ms"
    )
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=50)
    parser.add_argument("--hz", type=float, default=20.0, help="GIVEWAY_SNAPSHOT_HZ")
    parser.add_argument("--seconds", type=float, default=30.0, help="each run's time limit")
    parser.add_argument("--crowd", type=int, default=15, help="pedestrians per world")
    parser.add_argument("--scenario", default="a")
    parser.add_argument("--operator", default="noisy-best-response")
    parser.add_argument("--quiet", action="store_true", help="totals only")
    parser.add_argument(
        "--neat-job",
        action="store_true",
        help="run a NEAT train job (population 500) in the server's worker meanwhile",
    )
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="giveway-bench-") as tmp:
        port = free_port()
        url = f"sqlite:///{Path(tmp) / 'giveway.sqlite3'}"
        env = {
            **os.environ,
            "GIVEWAY_DATA_DIR": tmp,
            "GIVEWAY_DATABASE_URL": url,
            "GIVEWAY_PORT": str(port),
            "GIVEWAY_SNAPSHOT_HZ": str(args.hz),
        }
        warm_up_tokens = make_tokens(url, 1, args)
        baseline_tokens = make_tokens(url, 1, args)
        tokens = make_tokens(url, args.sessions, args)
        log = open(Path(tmp) / "serve.log", "wb")  # noqa: SIM115 - closed below
        server = subprocess.Popen(SERVE, env=env, stdout=log, stderr=log)
        base_url = f"http://127.0.0.1:{port}"
        try:
            wait_until_up(base_url, server)
            print(
                f"server pid {server.pid} on {base_url}, snapshot_hz {args.hz:g}, scenario "
                f"{args.scenario}, crowd {args.crowd}, {args.seconds:g} s runs"
            )
            # the first world of a process builds the map's grids: not part of the figures
            asyncio.run(play(base_url, warm_up_tokens, args.operator, speed=50))
            cpu = cpu_seconds(server.pid)
            stats, wall = asyncio.run(play(base_url, baseline_tokens, args.operator))
            alone = report("baseline (1 session)", stats, wall, args.hz, verbose=False)
            cpu_alone, cpu = (cpu_seconds(server.pid) - cpu) / wall, cpu_seconds(server.pid)
            job_id, token = None, ""
            if args.neat_job:
                token = admin_token(url)
                job_id = start_neat_job(base_url, token, args.scenario)
                print(f"NEAT job {job_id} running in the server's worker process")
            stats, wall = asyncio.run(play(base_url, tokens, args.operator))
            if job_id is not None:
                state = job_state(base_url, token, job_id)
                print(
                    f"NEAT job {job_id} after the load: {state['status']}, {state.get('message')}"
                )
                httpx.post(
                    f"{base_url}/api/jobs/{job_id}/cancel",
                    headers={"Authorization": f"Bearer {token}"},
                    timeout=10,
                )
            loaded = report(f"{args.sessions} sessions", stats, wall, args.hz, not args.quiet)
            cpu_loaded = (cpu_seconds(server.pid) - cpu) / wall
            print(f"median frame rate under load / alone: {loaded / alone:.2f}")
            print(
                f"server CPU: {cpu_alone:.3f} cores for one session, {cpu_loaded:.2f} cores "
                f"under load (one process: the GIL caps it near 1); machine load average "
                f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
            )
        finally:
            server.send_signal(signal.SIGTERM)
            server.wait(timeout=30)
            log.close()


def wait_until_up(base_url: str, server: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise SystemExit("the server exited; see its log")
        try:
            if httpx.get(f"{base_url}/api/health", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            time.sleep(0.2)
    raise SystemExit("the server did not start within 60 s")


if __name__ == "__main__":
    main()
