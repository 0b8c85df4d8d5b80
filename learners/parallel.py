"""How many cores training may use, and where its parallel work runs.

Two settings, both read from the environment when the caller passes nothing:

- ``GIVEWAY_TRAIN_JOBS``: threads for the forests, the SVM grid's cells, the CV folds and
  NEAT's evaluation.  Unset, a train job run by a queue worker leaves one core to the web
  app (``reserve=1``: cores − 1, at least 1) and ``giveway train`` takes every core.
- ``GIVEWAY_CLUSTER_URL``: the address of a dask.distributed scheduler
  (``tcp://host:8786``).  When it is set, :func:`compute_backend` connects a
  ``distributed.Client`` and runs the joblib calls inside it on the cluster's workers
  (joblib's Dask backend), with as many tasks at once as the cluster has threads.

Every parallel step gives the same result for a seed whichever of these runs it: each
task (a grid cell, a fold, a tree, a chunk of genomes) draws nothing at random and is
computed the same way wherever it runs.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = [
    "CLUSTER_ENV",
    "TRAIN_JOBS_ENV",
    "Backend",
    "available_cores",
    "compute_backend",
    "resolve_jobs",
]

TRAIN_JOBS_ENV = "GIVEWAY_TRAIN_JOBS"
CLUSTER_ENV = "GIVEWAY_CLUSTER_URL"
CONNECT_TIMEOUT_S = 10.0


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def resolve_jobs(n_jobs: int | None = None, *, reserve: int = 0) -> int:
    """The number of threads to use: ``n_jobs``, else ``GIVEWAY_TRAIN_JOBS``, else the cores.

    ``n_jobs=-1`` (or the setting ``all``) means every core; without either, every core
    but ``reserve`` of them, and at least one.
    """
    if n_jobs is None:
        setting = os.environ.get(TRAIN_JOBS_ENV, "").strip()
        if not setting:
            return max(available_cores() - max(reserve, 0), 1)
        if setting.lower() == "all":
            return available_cores()
        try:
            n_jobs = int(setting)
        except ValueError:
            raise ValueError(
                f"{TRAIN_JOBS_ENV} must be a positive whole number or 'all'; got {setting!r}"
            ) from None
        if n_jobs < 1:
            raise ValueError(f"{TRAIN_JOBS_ENV} must be at least 1; got {n_jobs}")
    if n_jobs == -1:
        return available_cores()
    if n_jobs < 1:
        raise ValueError(f"n_jobs must be at least 1 (or -1 for every core); got {n_jobs}")
    return int(n_jobs)


@dataclass(frozen=True)
class Backend:
    """Where the joblib calls of a training run go: here, or a dask.distributed cluster."""

    kind: str  # "local" or "dask"
    n_jobs: int  # tasks at once: local threads, or the cluster's worker threads
    address: str | None = None
    workers: int = 0

    def describe(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "n_jobs": self.n_jobs,
            "address": self.address,
            "workers": self.workers,
        }


@contextmanager
def compute_backend(
    n_jobs: int | None = None, *, cluster_url: str | None = None, reserve: int = 0
) -> Iterator[Backend]:
    """Run the block's joblib calls locally or on the cluster at ``cluster_url``.

    ``cluster_url`` defaults to ``GIVEWAY_CLUSTER_URL``; ``""`` forces local work.  On a
    cluster ``n_jobs`` becomes its number of worker threads (``n_jobs`` is then ignored).
    An unreachable scheduler raises ``OSError`` naming the address.
    """
    url = os.environ.get(CLUSTER_ENV, "").strip() if cluster_url is None else cluster_url
    if not url:
        yield Backend("local", resolve_jobs(n_jobs, reserve=reserve))
        return
    from distributed import Client  # only when a cluster is configured
    from joblib import parallel_config

    try:
        client = Client(url, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise OSError(
            f"cannot reach the dask scheduler at {url} ({CLUSTER_ENV}): {error}"
        ) from None
    try:
        threads = client.nthreads()
        backend = Backend("dask", max(sum(threads.values()), 1), url, len(threads))
        with client.as_current(), parallel_config(backend="dask", n_jobs=backend.n_jobs):
            yield backend
    finally:
        client.close()
