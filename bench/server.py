"""Load on the live server: N concurrent bot participants over loopback.

Starts ``giveway serve`` as a subprocess (temporary data directory, SQLite; by default all
its workers, one per core), creates a one-run study with N bot participants, and lets them
all play at once through the real HTTP + WebSocket path at real-time speed. Prints each
session's frame rate and decision round trip (decision sent -> ack received, i.e.
including the database commit), then the totals: frame rate, ack latency, the server's CPU
per session (all its processes), the median frame size and bytes per second per session,
and whether the runs kept real time (simulated seconds per streaming wall second), against
a baseline of one session alone measured in the same run, on the same server.

    python bench/server.py                          # 50 sessions at 20 Hz, then 100 at 10 Hz
    python bench/server.py --loads 20@25 --seconds 20 --crowd 30
    python bench/server.py --workers 1              # one app process, for comparison
    python bench/server.py --neat-job               # the same while a NEAT train job runs

Targets on the 2-core development machine: 50 sessions at 20 Hz hold >= 19 Hz with ack
p99 < 50 ms; 100 sessions at 10 Hz hold 10 Hz with p99 < 100 ms; median frame <= 1.5 KB;
<= 0.02 server cores per session. It reports; it does not assert.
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
from dataclasses import dataclass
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


def _stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def cpu_seconds(pid: int) -> float:
    """User + system CPU time so far of a process and all its live descendants (the
    serve process, its uvicorn workers, its job consumer); Linux /proc, NaN elsewhere."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        fields = _stat(int(entry.name)) if entry.name.isdigit() else None
        if fields is not None:
            parents[int(entry.name)] = int(fields[1])
    family, grew = {pid}, True
    while grew:
        more = {child for child, parent in parents.items() if parent in family} - family
        family |= more
        grew = bool(more)
    total = 0.0
    for member in family:
        fields = _stat(member)
        if fields is not None:
            total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK") if _stat(pid) is not None else float("nan")


def make_tokens(url: str, n: int, args: argparse.Namespace) -> list[str]:
    study.upgrade(url)
    engine = study.make_engine(url)
    overrides = {"*": {"crowd_size": args.crowd, "time_limit_s": args.seconds}}
    try:
        with study.make_session_factory(engine)() as session:
            created = study.create_study(
                session,
                name=f"bench {n} {os.urandom(3).hex()}",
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


@dataclass
class SteadyCPU:
    """The server's cores while every session streams: from the moment all have had a
    frame (every run opened) to the moment the first run ends."""

    server_pid: int
    start: tuple[float, float] | None = None  # (wall, server CPU s)
    end: tuple[float, float] | None = None

    @property
    def cores(self) -> float:
        if self.start is None or self.end is None or self.end[0] <= self.start[0]:
            return float("nan")
        return (self.end[1] - self.start[1]) / (self.end[0] - self.start[0])

    async def watch(self, bots: list[BotParticipant]) -> None:
        while self.end is None:
            await asyncio.sleep(0.25)
            if self.start is None and all(bot.stats.frames > 0 for bot in bots):
                self.start = (time.perf_counter(), cpu_seconds(self.server_pid))
            elif self.start is not None and any(bot.stats.run_ends for bot in bots):
                self.end = (time.perf_counter(), cpu_seconds(self.server_pid))


async def play(
    base_url: str,
    tokens: list[str],
    operator: str,
    speed: float = 1.0,
    steady: SteadyCPU | None = None,
) -> tuple[list[BotStats], float]:
    bots = [
        BotParticipant(base_url, token, bot_operator(operator, seed=i), speed=speed)
        for i, token in enumerate(tokens)
    ]
    started = time.perf_counter()
    watcher = asyncio.ensure_future(steady.watch(bots)) if steady is not None else None
    outcomes = await asyncio.gather(
        *(arrive(bot, i * ARRIVAL_GAP_S) for i, bot in enumerate(bots)), return_exceptions=True
    )
    if watcher is not None:
        watcher.cancel()
    stats = [o for o in outcomes if isinstance(o, BotStats)]
    failed = [o for o in outcomes if not isinstance(o, BotStats)]
    if failed:
        print(f"  {len(failed)} of {len(bots)} bots failed, e.g. {failed[0]!r}")
    return stats, time.perf_counter() - started


ARRIVAL_GAP_S = 0.02  # participants arrive 20 ms apart (100 in 2 s), not in the same instant


async def arrive(bot: BotParticipant, delay_s: float) -> BotStats:
    await asyncio.sleep(delay_s)
    return await bot.play()


def report(label: str, stats: list[BotStats], wall_s: float, hz: float, verbose: bool) -> float:
    rates = [s.frame_rate for s in stats]
    acks = [ms for s in stats for ms in s.ack_ms]
    if verbose:
        for i, s in enumerate(stats):
            p50, p99 = percentile(s.ack_ms, 50), percentile(s.ack_ms, 99)
            print(
                f"  session {i:3d}: {s.frame_rate:5.1f} frames/s, {s.decisions:3d} decisions, "
                f"ack p50 {p50:6.1f} ms  p99 {p99:6.1f} ms, real time x{real_time(s):.2f}"
            )
    print(
        f"{label}: {len(stats)} sessions in {wall_s:.1f} s | frame rate min "
        f"{min(rates):.1f} / median {statistics.median(rates):.1f} / target {hz:g} Hz | "
        f"{len(acks)} decisions, ack p50 {percentile(acks, 50):.1f} ms, "
        f"p99 {percentile(acks, 99):.1f} ms, max {max(acks, default=float('nan')):.1f} ms"
    )
    sizes = [b for s in stats for b in s.frame_bytes]
    per_s = [sum(s.frame_bytes) / s.streaming_s for s in stats if s.streaming_s > 0]
    speeds = [real_time(s) for s in stats]
    kept = sum(x >= REAL_TIME_KEPT for x in speeds)
    print(
        f"  frames: median {statistics.median(sizes):.0f} B (p99 {percentile(sizes, 99):.0f} B),"
        f" {statistics.median(per_s) / 1000:.1f} KB/s per session | real time: "
        f"sim s per wall s min {min(speeds):.2f} / median {statistics.median(speeds):.2f}; "
        f"{kept}/{len(stats)} runs kept real time (>= {REAL_TIME_KEPT:.2f})"
    )
    return statistics.median(rates)


REAL_TIME_KEPT = 30 / 33  # a 30 s run that streams for at most 33 s kept real time


def real_time(stats: BotStats) -> float:
    """Simulated seconds per wall second while frames flowed (1.0: real time)."""
    return stats.sim_time_s / stats.streaming_s if stats.streaming_s > 0 else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--loads",
        default="50@20,100@10",
        help="comma-separated SESSIONS@HZ loads, each on its own fresh server",
    )
    parser.add_argument("--seconds", type=float, default=30.0, help="each run's time limit")
    parser.add_argument("--crowd", type=int, default=15, help="pedestrians per world")
    parser.add_argument("--scenario", default="a")
    parser.add_argument("--operator", default="noisy-best-response")
    parser.add_argument("--workers", type=int, default=None, help="default: serve's (cores)")
    parser.add_argument("--quiet", action="store_true", help="totals only")
    parser.add_argument(
        "--neat-job",
        action="store_true",
        help="run a NEAT train job (population 500) in the server's worker meanwhile",
    )
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    for load in args.loads.split(","):
        sessions, hz = load.split("@")
        measure(args, int(sessions), float(hz))


def measure(args: argparse.Namespace, sessions: int, hz: float) -> None:
    """One load on a fresh server: warm-up, one session alone, then ``sessions`` at once."""
    with tempfile.TemporaryDirectory(prefix="giveway-bench-") as tmp:
        port = free_port()
        url = f"sqlite:///{Path(tmp) / 'giveway.sqlite3'}"
        env = {
            **os.environ,
            "GIVEWAY_DATA_DIR": tmp,
            "GIVEWAY_DATABASE_URL": url,
            "GIVEWAY_PORT": str(port),
            "GIVEWAY_SNAPSHOT_HZ": str(hz),
        }
        if args.workers is not None:
            env["GIVEWAY_WORKERS"] = str(args.workers)
        workers = args.workers or os.cpu_count() or 1
        warm_up_tokens = make_tokens(url, 2 * workers, args)
        baseline_tokens = make_tokens(url, 1, args)
        tokens = make_tokens(url, sessions, args)
        log = open(Path(tmp) / "serve.log", "wb")  # noqa: SIM115 - closed below
        server = subprocess.Popen(SERVE, env=env, stdout=log, stderr=log)
        base_url = f"http://127.0.0.1:{port}"
        try:
            wait_until_up(base_url, server)
            print(
                f"\nserver pid {server.pid} on {base_url}, {workers} worker(s), snapshot_hz "
                f"{hz:g}, scenario {args.scenario}, crowd {args.crowd}, {args.seconds:g} s runs"
            )
            # each worker's first world builds the map's grids: not part of the figures
            asyncio.run(play(base_url, warm_up_tokens, args.operator, speed=50))
            wait_until_idle(server.pid)
            cpu = cpu_seconds(server.pid)
            stats, wall = asyncio.run(play(base_url, baseline_tokens, args.operator))
            alone = report("baseline (1 session)", stats, wall, hz, verbose=False)
            cpu_alone, cpu = (cpu_seconds(server.pid) - cpu) / wall, cpu_seconds(server.pid)
            job_id, token = None, ""
            if args.neat_job:
                token = admin_token(url)
                job_id = start_neat_job(base_url, token, args.scenario)
                print(f"NEAT job {job_id} running in the server's worker process")
            bots_cpu = time.process_time()  # the bots run in this process
            steady = SteadyCPU(server.pid)
            stats, wall = asyncio.run(play(base_url, tokens, args.operator, steady=steady))
            bots_cores = (time.process_time() - bots_cpu) / wall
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
            loaded = report(f"{sessions} sessions", stats, wall, hz, not args.quiet)
            cpu_loaded = (cpu_seconds(server.pid) - cpu) / wall
            print(f"median frame rate under load / alone: {loaded / alone:.2f}")
            simulated = sum(s.sim_time_s for s in stats)
            print(
                f"server CPU (all its processes): {cpu_alone:.3f} cores for one session alone; "
                f"{cpu_loaded:.2f} cores under load = {cpu_loaded / sessions:.3f} per session; "
                f"machine load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
            )
            print(
                f"  per real-time session: {cpu_loaded * wall / simulated:.4f} cores (server CPU "
                f"s per simulated s, openings included); while all {sessions} streamed: "
                f"{steady.cores:.2f} cores = {steady.cores / sessions:.4f} per session"
            )
            print(f"the bots themselves (this process, same machine): {bots_cores:.2f} cores")
        finally:
            server.send_signal(signal.SIGTERM)
            server.wait(timeout=30)
            log.close()


def wait_until_idle(pid: int, cores: float = 0.05, limit_s: float = 120.0) -> None:
    """Waits until the server's processes use less than ``cores`` over a second: every
    worker builds the market's grids once (seconds of CPU), which must not be measured."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        before = cpu_seconds(pid)
        time.sleep(1.0)
        if cpu_seconds(pid) - before < cores:
            return
    print(f"warning: the server was still busy after {limit_s:g} s of warm-up")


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
