"""Where the compiled kernels' cache goes, and that editing a kernel's module starts a fresh one."""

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


def test_a_writable_package_keeps_the_cache_beside_it(monkeypatch, no_cache_dir):
    writable_only_under(monkeypatch, sim.jit.PACKAGE, no_cache_dir)
    assert sim.jit._cache_dir("d1") == str(sim.jit.PACKAGE / "__pycache__" / "numba-d1")


def test_a_read_only_package_caches_in_the_users_cache_then_the_temp_dir(monkeypatch, no_cache_dir):
    writable_only_under(monkeypatch, no_cache_dir / "home")
    home = no_cache_dir / "home" / ".cache" / "giveway" / "numba" / "d1"
    assert sim.jit._cache_dir("d1") == str(home)
    writable_only_under(monkeypatch, no_cache_dir / "tmp")
    user = f"giveway-numba-{os.getuid()}"
    assert sim.jit._cache_dir("d1") == str(no_cache_dir / "tmp" / user / "d1")


def test_nowhere_to_write_means_no_cache_not_a_failure(monkeypatch, no_cache_dir):
    writable_only_under(monkeypatch)
    assert sim.jit._cache_dir("d1") == ""


def test_numba_cache_dir_set_by_the_user_holds_sims_cache(monkeypatch, no_cache_dir):
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(no_cache_dir / "mine"))
    writable_only_under(monkeypatch, no_cache_dir)
    assert sim.jit._cache_dir("d1") == str(no_cache_dir / "mine" / "giveway-d1")


def test_other_numba_users_keep_their_cache_dir():
    assert sim.jit.CACHE_DIR
    assert numba.config.CACHE_DIR != sim.jit.CACHE_DIR  # set only while sim's kernels are made


def test_editing_a_kernels_module_changes_the_cache_digest(monkeypatch, tmp_path: Path):
    (tmp_path / "jit.py").write_text("# the decorators\n")
    (tmp_path / "kernels.py").write_text("from sim.jit import jit\nA = 1\n")
    (tmp_path / "plain.py").write_text("B = 1\n")
    monkeypatch.setattr(sim.jit, "PACKAGE", tmp_path)
    before = sim.jit.kernel_sources_digest()
    (tmp_path / "plain.py").write_text("B = 2\n")  # no kernels: the same cache
    assert sim.jit.kernel_sources_digest() == before
    (tmp_path / "kernels.py").write_text("from sim.jit import jit\nA = 2\n")
    assert sim.jit.kernel_sources_digest() != before


def test_a_directory_is_writable_only_if_a_file_can_be_made_in_it(tmp_path: Path):
    assert sim.jit._writable(tmp_path / "new" / "cache")
    assert (tmp_path / "new" / "cache").is_dir()
    (tmp_path / "file").write_text("")
    assert not sim.jit._writable(tmp_path / "file" / "cache")


def test_caches_of_earlier_sources_beside_the_package_are_removed(monkeypatch, tmp_path: Path):
    monkeypatch.setattr(sim.jit, "PACKAGE", tmp_path)
    caches = tmp_path / "__pycache__"
    for name in ("numba-old1", "numba-old2", "numba-now"):
        (caches / name).mkdir(parents=True)
        (caches / name / "kernel.nbi").write_text("index")
    (caches / "steering.cpython-311.pyc").write_text("bytecode")
    removed = sim.jit.prune_stale_caches(str(caches / "numba-now"))
    assert sorted(d.name for d in removed) == ["numba-old1", "numba-old2"]
    assert sorted(p.name for p in caches.iterdir()) == ["numba-now", "steering.cpython-311.pyc"]
    assert (caches / "numba-now" / "kernel.nbi").read_text() == "index"


def test_shared_cache_directories_are_never_pruned(monkeypatch, tmp_path: Path):
    monkeypatch.setattr(sim.jit, "PACKAGE", tmp_path / "site" / "sim")
    shared = tmp_path / "home" / ".cache" / "giveway" / "numba"
    for name in ("other-install", "mine"):
        (shared / name).mkdir(parents=True)
    assert sim.jit.prune_stale_caches(str(shared / "mine")) == []
    assert sim.jit.prune_stale_caches("") == []
    assert sorted(p.name for p in shared.iterdir()) == ["mine", "other-install"]
