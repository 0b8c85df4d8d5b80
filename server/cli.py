"""The ``giveway`` command: one typer app, commands registered per audience."""

from __future__ import annotations

import importlib
import pkgutil

import typer
from pydantic import ValidationError

import server.commands
from server.settings import get_settings

app = typer.Typer(help="giveway: human-in-the-loop micro-conflict studies.", no_args_is_help=True)


@app.callback()
def check_settings() -> None:
    """giveway: human-in-the-loop micro-conflict studies."""
    # A bad GIVEWAY_* variable is said in one line per variable, not as a traceback.
    try:
        get_settings()
    except ValidationError as error:
        for problem in error.errors():
            name = "GIVEWAY_" + "_".join(str(part) for part in problem["loc"]).upper()
            typer.echo(f"giveway: {name}={problem.get('input')!s}: {problem['msg']}", err=True)
        raise typer.Exit(2) from None


def _register_commands() -> None:
    for module_info in pkgutil.iter_modules(server.commands.__path__):
        module = importlib.import_module(f"server.commands.{module_info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(app)


_register_commands()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
