"""Compiled kernels: numba's ``njit``/``vectorize`` with an on-disk cache wherever sim is installed.

numba caches machine code beside the module (``sim/__pycache__``).  When that directory
is read-only (an installed wheel owned by root, a read-only image) the cache goes to
``$NUMBA_CACHE_DIR`` if set, else to the first writable of ``~/.cache/giveway/numba`` and a
per-user directory under the system temp dir (mode 0700, refused if another user owns
it: cache files are pickles).  If none is writable, kernels are compiled in every
process (a few seconds at start-up) instead of failing.  No ``fastmath`` and no
``parallel``: the kernels give the same bits as the numpy they replace, run after run.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
import numpy as np

F = TypeVar("F", bound=Callable[..., Any])


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        if hasattr(os, "getuid") and directory.stat().st_uid != os.getuid():
            return False
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def _cache_dir() -> str | None:
    """Where numba should write its cache, or None to let it use ``sim/__pycache__``."""
    if numba.config.CACHE_DIR or _writable(Path(__file__).parent / "__pycache__"):
        return None
    user = f"giveway-numba-{os.getuid()}" if hasattr(os, "getuid") else "giveway-numba"
    for candidate in (
        Path.home() / ".cache" / "giveway" / "numba",
        Path(tempfile.gettempdir()) / user,
    ):
        if _writable(candidate):
            return str(candidate)
    return ""


_fallback = _cache_dir()
if _fallback:
    numba.config.CACHE_DIR = _fallback  # read when each kernel is decorated
CACHING = _fallback != ""  # False: nowhere to write, every process compiles


def jit(function: F) -> F:
    """``numba.njit`` with the cache (when there is one)."""
    return cast(F, numba.njit(cache=CACHING)(function))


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
            self._ufunc = numba.vectorize([signature], cache=CACHING)(self._function)
        return self._ufunc(*args)


def ufunc(arity: int) -> Callable[[Callable[..., float]], Any]:
    """A numpy ufunc of ``arity`` float64 inputs compiled from a scalar function (broadcasts)."""
    return lambda function: _LazyUfunc(function, arity)
