"""Export throughput and memory: 1,000,000 decisions streamed as every format.

    python bench/export.py [--rows 1000000] [--small 100000] [--formats csv,jsonl,parquet,arff]
                           [--generic] [--no-trace]

Builds a temporary SQLite database through the migrations, bulk-inserts ``--rows``
decisions (``--small`` of them in study 1, the rest in study 2), then streams each format
with ``write_decisions`` (what ``giveway export`` and the routes use) to /dev/null, in a
fresh process each time, once for study 1 and once for everything.  Baselines measured in
the same run: reading the rows (``decision_rows``, dicts) and the columns
(``decision_columns``) without encoding anything.  It prints rows per second of wall time
and of the process's CPU time (the machine may be shared), the CPU rate over that of
reading the columns alone, and the peak memory: the peak RSS above what the process had
before the export started, and the tracemalloc peak of Python allocations (a second,
slower pass).  Flat memory: the ``--small`` and the full export peak alike.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

# bench/sim.py would shadow the sim package: keep bench/ off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

from sqlalchemy import insert, select  # noqa: E402

from sim.features import FEATURE_NAMES  # noqa: E402
from study.db import make_engine, make_session_factory, upgrade  # noqa: E402
from study.export import decision_columns, decision_rows  # noqa: E402
from study.export_formats import FORMATS, write_decisions, write_export  # noqa: E402
from study.models import Decision, Participant, Run, Study, utcnow  # noqa: E402

DECISIONS_PER_RUN = 100
RUNS_PER_PARTICIPANT = 10
INSERT_CHUNK = 20_000  # rows per executemany
GENERIC = "/r"  # suffix: the format through stream_export over decision_rows


def _study(connection: Any, name: str, n_runs: int, first_participant: int) -> list[int]:
    """Insert a study with its participants and ``n_runs`` runs; returns the run ids."""
    study_id = connection.execute(
        insert(Study).values(
            name=name,
            scenario_order=["a", "b"],
            runs_per_scenario=RUNS_PER_PARTICIPANT // 2,
            practice=False,
            instructions="",
            consent_text="",
            crowd_overrides={},
            status="open",
            created_at=utcnow(),
        )
    ).inserted_primary_key[0]
    run_ids: list[int] = []
    n_participants = -(-n_runs // RUNS_PER_PARTICIPANT)
    for p in range(n_participants):
        participant_id = connection.execute(
            insert(Participant).values(
                study_id=study_id,
                token_hash=f"{first_participant + p:064x}",
                created_at=utcnow(),
            )
        ).inserted_primary_key[0]
        for position in range(min(RUNS_PER_PARTICIPANT, n_runs - len(run_ids))):
            run_ids.append(
                connection.execute(
                    insert(Run).values(
                        participant_id=participant_id,
                        study_id=study_id,
                        position=position,
                        scenario="ab"[position % 2],
                        config_overrides={},
                        seed=random.randrange(2**31),
                        is_practice=False,
                        status="finished",
                    )
                ).inserted_primary_key[0]
            )
    return run_ids


_DECISION_COLUMNS = (
    *FEATURE_NAMES,
    "run_id",
    "conflict_id",
    "decision_index",
    "conflict_index",
    "game_index",
    "sim_time",
    "n_opponents",
    "opponents",
    "label",
    "decided_by",
    "operator",
    "reaction_time_ms",
    "created_at",
)


def _decisions(run_ids: list[int], created_at: Any, rng: random.Random) -> Iterator[tuple]:
    """Decision rows as DBAPI tuples in ``_DECISION_COLUMNS`` order (values pre-processed)."""
    features = [tuple(rng.random() * 20 for _ in FEATURE_NAMES) for _ in range(10_007)]
    opponents = [json.dumps([i]) for i in range(17)]
    k = 0
    for run_id in run_ids:
        human = run_id % 2 == 0
        for index in range(DECISIONS_PER_RUN):
            k += 1
            yield (
                *features[k % len(features)],
                run_id,
                None,
                index,
                index // 4,
                index % 4,
                index * 1.03,
                1 + index % 3,
                opponents[index % 17],
                "CD"[rng.random() < 0.4],
                "human" if human else "bot",
                None if human else "noisy-best-response",
                rng.uniform(200, 2000) if human else None,
                created_at,
            )


def build_database(url: str, rows: int, small: int) -> float:
    """Migrate and fill the database; returns the rows inserted per second.

    Decisions go in through the driver's executemany in chunks, with their values
    converted once up front: SQLAlchemy's per-row parameter handling would triple the time.
    """
    upgrade(url)
    engine = make_engine(url)
    rng = random.Random(7)
    table = Decision.__table__
    bind_created = table.c.created_at.type.bind_processor(engine.dialect)
    created_at = utcnow() if bind_created is None else bind_created(utcnow())
    sql = (
        f"INSERT INTO decisions ({', '.join(_DECISION_COLUMNS)}) "
        f"VALUES ({', '.join('?' for _ in _DECISION_COLUMNS)})"
    )
    start = time.perf_counter()
    with engine.begin() as connection:
        run_ids = _study(connection, "small", small // DECISIONS_PER_RUN, 0)
        run_ids += _study(connection, "large", (rows - small) // DECISIONS_PER_RUN, 10**6)
        decisions = _decisions(run_ids, created_at, rng)
        while chunk := list(itertools.islice(decisions, INSERT_CHUNK)):
            connection.exec_driver_sql(sql, chunk)
    elapsed = time.perf_counter() - start
    engine.dispose()
    return rows / elapsed


def _rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


class _CountingNull:
    """/dev/null that counts the bytes it swallows."""

    def __init__(self) -> None:
        self.bytes = 0
        self._file = open(os.devnull, "wb")  # noqa: SIM115

    def write(self, data: bytes) -> int:
        self.bytes += len(data)
        return self._file.write(data)

    def flush(self) -> None:
        self._file.flush()


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def child(url: str, what: str, study: int | None, trace: bool) -> dict[str, Any]:
    """One measurement, in its own process so that peak memory is its own."""
    import pandas  # noqa: F401  (pyarrow imports it on first use: a one-time cost, left out)

    engine = make_engine(url)
    with make_session_factory(engine)() as session:
        session.execute(select(1))  # connect and warm up before the baseline RSS
        rss_before = _rss_kb()
        if trace:
            tracemalloc.start()
        start, cpu = time.perf_counter(), _cpu_seconds()
        sink = _CountingNull()
        if what == "rows":
            count = sum(1 for _ in decision_rows(session, study_id=study))
        elif what == "columns":
            count = sum(len(page[0]) for page in decision_columns(session, study_id=study))
        elif what.endswith(GENERIC):
            count = write_export(decision_rows(session, study_id=study), what[:-2], sink)
        else:
            count = write_decisions(session, what, sink, study_id=study)
        seconds, cpu = time.perf_counter() - start, _cpu_seconds() - cpu
        peak = tracemalloc.get_traced_memory()[1] if trace else 0
    engine.dispose()
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "rows": count,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "bytes": sink.bytes,
        "rss_delta_mb": max(0, maxrss - rss_before) / 1024,
        "traced_peak_mb": peak / 2**20,
    }


def _measure(url: str, what: str, study: int | None, trace: bool) -> dict[str, Any]:
    args = [sys.executable, __file__, "--child", what, "--url", url]
    args += ["--study", str(study)] if study is not None else []
    args += ["--trace"] if trace else []
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--small", type=int, default=100_000)
    parser.add_argument("--formats", default=",".join(FORMATS))
    parser.add_argument(
        "--generic", action="store_true", help="also time stream_export over decision_rows"
    )
    parser.add_argument("--no-trace", action="store_true", help="skip the tracemalloc pass")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    parser.add_argument("--study", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.url, args.child, args.study, args.trace)))
        return

    formats = args.formats.split(",")
    measured = ["rows", "columns", *formats]
    measured += [f + GENERIC for f in formats] if args.generic else []
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    with tempfile.TemporaryDirectory(prefix="giveway-bench-") as folder:
        url = f"sqlite:///{Path(folder) / 'bench.sqlite3'}"
        print(f"inserting {args.rows:,} decisions ...", flush=True)
        print(f"  bulk insert: {build_database(url, args.rows, args.small):,.0f} rows/s")
        print(
            f"{'what':12} {'rows':>9} {'rows/s':>9} {'rows/cpu-s':>10} {'x read':>6} "
            f"{'MB out':>7} {'RSS peak MB':>11} {'traced MB':>9}"
        )
        read_rate: float | None = None
        for what in measured:
            for study, rows in ((1, args.small), (None, args.rows)):
                fast = _measure(url, what, study, trace=False)
                traced = None if args.no_trace else _measure(url, what, study, trace=True)
                assert fast["rows"] == rows, (what, fast["rows"], rows)
                rate = rows / fast["seconds"]
                cpu_rate = rows / max(fast["cpu_seconds"], 1e-9)
                if what == "columns" and study is None:
                    read_rate = cpu_rate
                ratio = f"{cpu_rate / read_rate:6.2f}" if read_rate else f"{'-':>6}"
                peak = f"{traced['traced_peak_mb']:9.1f}" if traced else f"{'-':>9}"
                print(
                    f"{what:12} {rows:>9,} {rate:>9,.0f} {cpu_rate:>10,.0f} {ratio} "
                    f"{fast['bytes'] / 2**20:7.1f} {fast['rss_delta_mb']:11.1f} {peak}",
                    flush=True,
                )
    print(f"load average {os.getloadavg()[0]:.1f}")
    print("x read: CPU rate over that of reading the columns alone (1.00 = encoding is free)")


if __name__ == "__main__":
    main()
