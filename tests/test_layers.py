"""sim and learners never import study, server, FastAPI or SQLAlchemy (fresh process)."""

from __future__ import annotations

import subprocess
import sys

import pytest

FORBIDDEN = ("study", "server", "fastapi", "sqlalchemy")


@pytest.mark.parametrize("package", ["sim", "learners"])
def test_lower_layers_do_not_import_upper_ones(package: str) -> None:
    code = (
        "import importlib, pkgutil, sys\n"
        f"import {package}\n"
        f"for m in pkgutil.walk_packages({package}.__path__, '{package}.'):\n"
        "    if m.name.endswith('.gym'):\n"
        "        continue\n"
        "    importlib.import_module(m.name)\n"
        f"bad = sorted(n for n in sys.modules if n.split('.')[0] in {FORBIDDEN!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{package} pulled in: {out.stdout.strip()}"
