"""``giveway admin …``: accounts from the shell (the first admin, tokens for scripts).

Passwords are read from a hidden prompt, twice, or from standard input with
``--password-stdin``; there is no default password and none is ever printed.
"""

from __future__ import annotations

import sys
from enum import StrEnum
from typing import Annotated

import typer
from sqlalchemy.orm import Session

from server.commands.database import cli_session
from study import accounts
from study.models import User
from study.tokens import create_api_token


class Role(StrEnum):
    experimenter = "experimenter"
    admin = "admin"


EmailOption = Annotated[str, typer.Option("--email", help="the user's email address")]
PasswordStdinOption = Annotated[
    bool, typer.Option("--password-stdin", help="read the password from standard input")
]


def _read_password(from_stdin: bool) -> str:
    if not from_stdin:
        prompted: str = typer.prompt("Password", hide_input=True, confirmation_prompt=True)
        return prompted
    password = sys.stdin.readline().rstrip("\r\n")
    if not password:
        typer.echo("error: no password on standard input", err=True)
        raise typer.Exit(1)
    return password


def _user(session: Session, email: str) -> User:
    user = accounts.user_by_email(session, email=email)
    if user is None:
        typer.echo(f"error: no user {email}", err=True)
        raise typer.Exit(1)
    return user


def create_user(
    email: EmailOption,
    role: Annotated[Role, typer.Option("--role", help="experimenter or admin")],
    password_stdin: PasswordStdinOption = False,
) -> None:
    """Create an account (e.g. the first admin); asks for its password twice."""
    password = _read_password(password_stdin)
    with cli_session() as session:
        user = accounts.create_user(session, email=email, password=password, role=role.value)
        typer.echo(f"created {user.role} {user.email} (id {user.id})")


def list_users() -> None:
    """List the accounts: id, role, status, email, last login."""
    with cli_session() as session:
        for user in accounts.list_users(session):
            status = "active" if user.is_active else "disabled"
            last = user.last_login_at.isoformat(timespec="seconds") if user.last_login_at else "-"
            typer.echo(f"{user.id}\t{user.role}\t{status}\t{user.email}\tlast login {last}")


def create_token(
    email: EmailOption,
    name: Annotated[str, typer.Option(help="what the token is for")] = "cli",
) -> None:
    """Print a new API token for the user (shown this once; send it as a Bearer token)."""
    with cli_session() as session:
        user = _user(session, email)
        if not user.is_active:
            typer.echo(f"error: {user.email} is disabled", err=True)
            raise typer.Exit(1)
        token = create_api_token(session, user=user, name=name)
        typer.echo(f"API token {name!r} for {user.email} (shown once, keep it safe):", err=True)
        typer.echo(token)


def set_password(email: EmailOption, password_stdin: PasswordStdinOption = False) -> None:
    """Give a user a new password (they are logged out everywhere)."""
    password = _read_password(password_stdin)
    with cli_session() as session:
        user = accounts.set_password(
            session, user_id=_user(session, email).id, new_password=password
        )
        typer.echo(f"new password set for {user.email}")


def disable_user(email: EmailOption) -> None:
    """Lock a user out: no login; their sessions end and their API tokens are revoked."""
    with cli_session() as session:
        user = accounts.disable_user(session, user_id=_user(session, email).id)
        typer.echo(f"disabled {user.email}")


def register(app: typer.Typer) -> None:
    """Add ``admin`` (create-user, list-users, create-token, …) to ``giveway``."""
    admin_app = typer.Typer(help="Accounts of experimenters and admins.", no_args_is_help=True)
    admin_app.command("create-user")(create_user)
    admin_app.command("list-users")(list_users)
    admin_app.command("create-token")(create_token)
    admin_app.command("set-password")(set_password)
    admin_app.command("disable-user")(disable_user)
    app.add_typer(admin_app, name="admin")
