"""The ``giveway`` command: one typer app, commands registered per audience."""

from __future__ import annotations

import importlib
import pkgutil

import typer

import server.commands

app = typer.Typer(help="giveway: human-in-the-loop micro-conflict studies.", no_args_is_help=True)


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
