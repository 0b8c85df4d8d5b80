"""Where the compiled kernels' cache goes when sim's own directory is read-only."""

from __future__ import annotations

import os
from pathlib import Path

import numba
import pytest

import sim.jit


@pytest.fixture
def no_cache_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    monkeypatch.setattr(Path, "home", lambda: tmp_path / "home")
    monkeypatch.setattr(sim.jit.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    return tmp_path


def writable_only_under(monkeypatch: pytest.MonkeyPatch, *roots: Path) -> None:
    monkeypatch.setattr(
        sim.jit, "_writable", lambda d: any(Path(d).is_relative_to(r) for r in roots)
    )


def test_a_writable_package_keeps_numbas_own_cache_beside_it(monkeypatch, no_cache_dir):
    writable_only_under(monkeypatch, Path(sim.jit.__file__).parent, no_cache_dir)
    assert sim.jit._cache_dir() is None


def test_a_read_only_package_caches_in_the_users_cache_then_the_temp_dir(monkeypatch, no_cache_dir):
    writable_only_under(monkeypatch, no_cache_dir / "home")
    assert sim.jit._cache_dir() == str(no_cache_dir / "home" / ".cache" / "giveway" / "numba")
    writable_only_under(monkeypatch, no_cache_dir / "tmp")
    user = f"giveway-numba-{os.getuid()}"
    assert sim.jit._cache_dir() == str(no_cache_dir / "tmp" / user)


def test_nowhere_to_write_means_no_cache_not_a_failure(monkeypatch, no_cache_dir):
    writable_only_under(monkeypatch)
    assert sim.jit._cache_dir() == ""


def test_numba_cache_dir_set_by_the_user_wins(monkeypatch, no_cache_dir):
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(no_cache_dir / "mine"))
    writable_only_under(monkeypatch)
    assert sim.jit._cache_dir() is None


def test_a_directory_is_writable_only_if_a_file_can_be_made_in_it(tmp_path: Path):
    assert sim.jit._writable(tmp_path / "new" / "cache")
    assert (tmp_path / "new" / "cache").is_dir()
    (tmp_path / "file").write_text("")
    assert not sim.jit._writable(tmp_path / "file" / "cache")
