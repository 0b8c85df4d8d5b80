"""``giveway study create|links|list`` and ``giveway export``: studies from the shell."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from server.commands.database import cli_session
from server.settings import get_settings
from study import (
    create_participants,
    create_study,
    list_studies,
)
from study.accounts import user_by_email
from study.export_formats import FORMATS, write_decisions
from study.studies import get_study

EXPORT_FORMATS = FORMATS


def _links(base_url: str | None, tokens: list[str]) -> list[str]:
    base = (base_url or get_settings().base_url).rstrip("/")
    return [f"{base}/p/{token}" for token in tokens]


def scenario_list(text: str) -> list[str]:
    """``a,b,d`` as a list; an empty entry (``a,,b``, a trailing comma) is an error."""
    order = [part.strip() for part in text.split(",")]
    if not all(order):
        raise typer.BadParameter(
            f"{text!r} has an empty scenario (e.g. a,,b); list them like a,b,d",
            param_hint="--scenarios",
        )
    return order


def create(
    name: Annotated[str, typer.Option(help="study name")],
    scenarios: Annotated[str, typer.Option(help="scenario order, comma-separated, e.g. a,b,d")],
    runs_per_scenario: Annotated[int, typer.Option(min=1, help="runs of each scenario")] = 1,
    practice: Annotated[bool, typer.Option(help="start with a practice run")] = True,
    practice_scenario: Annotated[
        str | None, typer.Option(help="scenario of the practice run (default: the first)")
    ] = None,
    links: Annotated[int, typer.Option(min=0, help="participant links to print")] = 5,
    base_url: Annotated[
        str | None, typer.Option(help="where participants reach the app (default: settings)")
    ] = None,
    instructions_file: Annotated[
        Path | None, typer.Option(exists=True, dir_okay=False, help="instructions text")
    ] = None,
    consent_file: Annotated[
        Path | None, typer.Option(exists=True, dir_okay=False, help="consent text")
    ] = None,
    overrides: Annotated[
        str | None,
        typer.Option(help='scenario overrides as JSON: {"*": {...}, "b": {"crowd_size": 40}}'),
    ] = None,
    owner: Annotated[
        str | None, typer.Option(help="owner's email (default: none, only admins see it)")
    ] = None,
    max_participants: Annotated[
        int | None, typer.Option(min=1, help="cap on participants (default: none)")
    ] = None,
) -> None:
    """Create a study and print one participant link per line."""
    order = scenario_list(scenarios)
    crowd_overrides: dict[str, Any] = {}
    if overrides:
        try:
            crowd_overrides = json.loads(overrides)
        except json.JSONDecodeError as exc:
            raise typer.BadParameter(f"not JSON: {exc}", param_hint="--overrides") from None
        if not isinstance(crowd_overrides, dict):
            raise typer.BadParameter("must be a JSON object", param_hint="--overrides")
    with cli_session() as session:
        owner_id = None
        if owner is not None:
            found = user_by_email(session, email=owner)
            if found is None:
                raise typer.BadParameter(f"no user has the email {owner!r}", param_hint="--owner")
            owner_id = found.id
        study = create_study(
            session,
            name=name,
            scenarios=order,
            owner_id=owner_id,
            max_participants=max_participants,
            runs_per_scenario=runs_per_scenario,
            practice=practice,
            practice_scenario=practice_scenario,
            instructions=instructions_file.read_text() if instructions_file else "",
            consent_text=consent_file.read_text() if consent_file else "",
            crowd_overrides=crowd_overrides,
        )
        created = create_participants(session, study_id=study.id, n=links)
        typer.echo(
            f"study {study.id} {study.name!r}: scenarios {','.join(study.scenario_order)} "
            f"x {study.runs_per_scenario}, practice {'on' if study.practice else 'off'}; "
            f"{len(created)} participant link(s):",
            err=True,
        )
        for link in _links(base_url, [token for _, token in created]):
            typer.echo(link)


def add_links(
    study: Annotated[int, typer.Option(help="study id")],
    n: Annotated[int, typer.Option(min=1, help="how many links")] = 1,
    base_url: Annotated[str | None, typer.Option(help="default: settings")] = None,
) -> None:
    """Print ``n`` new participant links for an open study."""
    with cli_session() as session:
        created = create_participants(session, study_id=study, n=n)
        for link in _links(base_url, [token for _, token in created]):
            typer.echo(link)


def list_command() -> None:
    """List the studies, newest first."""
    with cli_session() as session:
        for study in list_studies(session):
            typer.echo(
                f"{study.id}\t{study.status}\t{','.join(study.scenario_order)} "
                f"x{study.runs_per_scenario}\t{len(study.participants)} participants\t{study.name}"
            )


def export(
    study: Annotated[int | None, typer.Option(help="study id (default: all studies)")] = None,
    format: Annotated[str, typer.Option("--format", help=" | ".join(EXPORT_FORMATS))] = "csv",
    out: Annotated[str, typer.Option(help="output file, '-' for standard output")] = "-",
    scenario: Annotated[str | None, typer.Option(help="only this scenario")] = None,
    participant: Annotated[int | None, typer.Option(help="only this participant id")] = None,
    decided_by: Annotated[str | None, typer.Option(help="human, model or bot")] = None,
    include_practice: Annotated[bool, typer.Option(help="include practice runs")] = False,
) -> None:
    """Export the recorded decisions (13 features, label, context), one row each.

    Columns and units: docs/data-dictionary.md.
    """
    if format not in EXPORT_FORMATS:
        raise typer.BadParameter(
            f"{format!r} is not one of {', '.join(EXPORT_FORMATS)}", param_hint="--format"
        )
    with cli_session() as session:
        if study is not None:
            get_study(session, study_id=study)  # a clear error for an unknown id
        count = write_decisions(
            session,
            format,
            sys.stdout.buffer if out == "-" else out,
            study_id=study,
            scenario=scenario,
            participant_id=participant,
            decided_by=decided_by,
            include_practice=include_practice,
        )
        typer.echo(f"wrote {count} decision row(s) to {out}", err=True)


def register(app: typer.Typer) -> None:
    """Add ``study`` (create, links, list) and ``export`` to the ``giveway`` command."""
    study_app = typer.Typer(help="Studies and participant links.", no_args_is_help=True)
    study_app.command("create")(create)
    study_app.command("links")(add_links)
    study_app.command("list")(list_command)
    app.add_typer(study_app, name="study")
    app.command("export")(export)
