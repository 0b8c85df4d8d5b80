"""Compiled kernels: numba's ``njit``/``vectorize`` with an on-disk cache wherever sim is installed.

numba keys a cached kernel on its own source file only: a kernel that calls a kernel of
another module (the roll-out calls the steering's) would keep running the old callee after
that module changed.  So the cache lives in a directory named after a digest of every sim
module that compiles kernels: editing any of them starts a fresh cache.  That directory is
``sim/__pycache__/numba-<digest>`` when sim's directory is writable, else under
``$NUMBA_CACHE_DIR`` if set, else ``~/.cache/giveway/numba``, else a per-user directory
under the system temp dir (mode 0700, refused if another user owns it: cache files are
pickles).  If none is writable, kernels are compiled in every process (~20 s of CPU at
start-up) instead of failing.  Caches of earlier sources in sim's own ``__pycache__`` are
removed at import.  The directory is set only while sim's kernels are created,
so other numba users in the process keep their own cache.  No ``fastmath`` and no
``parallel``: the kernels give the same bits as the numpy they replace, run after run.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
import numpy as np

F = TypeVar("F", bound=Callable[..., Any])
PACKAGE = Path(__file__).parent


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        if hasattr(os, "getuid") and directory.stat().st_uid != os.getuid():
            return False
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def kernel_sources_digest() -> str:
    """Digest of the sim modules that compile kernels (they import this one)."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.glob("*.py")):
        source = path.read_bytes()
        if path.name == "jit.py" or b"from sim.jit import" in source:
            digest.update(path.name.encode() + b"\0" + source)
    return digest.hexdigest()[:16]


def _cache_dir(digest: str) -> str:
    """Where sim's kernels are cached, or "" when nowhere is writable."""
    user = f"giveway-numba-{os.getuid()}" if hasattr(os, "getuid") else "giveway-numba"
    candidates = [PACKAGE / "__pycache__" / f"numba-{digest}"]
    if numba.config.CACHE_DIR:
        candidates = [Path(numba.config.CACHE_DIR) / f"giveway-{digest}"]
    candidates += [
        Path.home() / ".cache" / "giveway" / "numba" / digest,
        Path(tempfile.gettempdir()) / user / digest,
    ]
    for candidate in candidates:
        if _writable(candidate):
            return str(candidate)
    return ""


def prune_stale_caches(current: str) -> list[Path]:
    """Removes the caches of earlier sources (``numba-<other digest>``) beside ``current``,
    when that is sim's own ``__pycache__``: it belongs to this install, and every edit of a
    kernel's module left one more behind. Shared directories (the user's cache, the temp
    dir, ``$NUMBA_CACHE_DIR``) are left alone: another install may be using them."""
    here = Path(current) if current else None
    if here is None or here.parent != PACKAGE / "__pycache__":
        return []
    stale = [d for d in here.parent.glob("numba-*") if d != here and d.is_dir()]
    for directory in stale:
        shutil.rmtree(directory, ignore_errors=True)  # another process may prune it too
    return stale


CACHE_DIR = _cache_dir(kernel_sources_digest())
prune_stale_caches(CACHE_DIR)
CACHING = CACHE_DIR != ""  # False: nowhere to write, every process compiles


@contextlib.contextmanager
def _sims_cache() -> Iterator[None]:
    """numba reads its cache directory when a kernel is created: point it at sim's meanwhile."""
    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR
    try:
        yield
    finally:
        numba.config.CACHE_DIR = before


def jit(function: F) -> F:
    """``numba.njit`` with sim's cache (when there is one)."""
    with _sims_cache():
        return cast(F, numba.njit(cache=CACHING)(function))


def fitted(array: Any, shape: tuple[int, ...], dtype: type = np.float64) -> Any:
    """``array`` (or a scalar) broadcast to ``shape``, contiguous, as ``dtype``: what a
    kernel takes. No copy when it already is all that."""
    value = np.asarray(array)
    if value.shape != shape:
        value = np.broadcast_to(value, shape)
    return np.ascontiguousarray(value, dtype=dtype)


def flat_broadcast(*arrays: Any) -> tuple[tuple[int, ...], list[Any]]:
    """The common broadcast shape, and each input broadcast to it as a flat float64 array."""
    parts = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in arrays))
    return parts[0].shape, [np.ascontiguousarray(p).reshape(-1) for p in parts]


class _LazyUfunc:
    """A numba ufunc built at its first call: building one costs ~0.1 s even from the cache."""

    def __init__(self, function: Callable[..., float], arity: int) -> None:
        self._function, self._arity = function, arity
        self._ufunc: Any = None
        self.__doc__ = function.__doc__

    def __call__(self, *args: Any) -> Any:
        if self._ufunc is None:
            signature = f"float64({', '.join(['float64'] * self._arity)})"
            with _sims_cache():
                self._ufunc = numba.vectorize([signature], cache=CACHING)(self._function)
        return self._ufunc(*args)


def ufunc(arity: int) -> Callable[[Callable[..., float]], Any]:
    """A numpy ufunc of ``arity`` float64 inputs compiled from a scalar function (broadcasts)."""
    return lambda function: _LazyUfunc(function, arity)
