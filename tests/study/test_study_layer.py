"""study sits below the server: importing it never pulls in FastAPI or server/."""

from __future__ import annotations

import subprocess
import sys


def test_study_does_not_import_the_web_layer() -> None:
    code = (
        "import importlib, pkgutil, sys\n"
        "import study, migrations\n"
        "for m in pkgutil.walk_packages(study.__path__, 'study.'):\n"
        "    importlib.import_module(m.name)\n"
        "web = ('server', 'fastapi', 'starlette')\n"
        "bad = sorted(n for n in sys.modules if n.split('.')[0] in web)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
