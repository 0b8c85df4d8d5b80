"""``giveway bots``: bot participants play a study through the real HTTP + WebSocket path.

The command creates ``--participants`` new participants of the study directly in the
database (so it runs where the server's database is reachable), labelled
``bot-<operator>-<n>``: the server treats exactly those as bots (``decided_by = "bot"``,
speed-up allowed, the full decision request revealed to their operator). Then each one
plays its whole study against the server at ``--url``, concurrently.
"""

from __future__ import annotations

import asyncio
import secrets
import statistics
from typing import Annotated

import typer

from server.bot_client import BotError, BotParticipant, BotStats
from server.deps import BOT_LABEL_PREFIX


def create_bot_participants(study_id: int, n: int, operator: str) -> list[str]:
    """``n`` new bot participants of ``study_id``; returns their link tokens."""
    from server.settings import get_settings
    from study import create_participants, make_engine, make_session_factory, upgrade

    url = get_settings().resolved_database_url
    upgrade(url)
    engine = make_engine(url)
    batch = secrets.token_hex(3)  # labels stay unique across several `giveway bots` calls
    labels = [f"{BOT_LABEL_PREFIX}{operator}-{batch}-{i}" for i in range(n)]
    try:
        with make_session_factory(engine)() as session:
            created = create_participants(session, study_id=study_id, n=n, external_labels=labels)
            return [token for _, token in created]
    finally:
        engine.dispose()


async def play_all(url: str, tokens: list[str], operator: str, speed: float) -> list[BotStats]:
    from sim.operators import bot_operator

    bots = [
        BotParticipant(url, token, bot_operator(operator, seed=i), speed=speed)
        for i, token in enumerate(tokens)
    ]
    return list(await asyncio.gather(*(bot.play() for bot in bots)))


def bots(
    study: Annotated[int, typer.Option(help="study id")],
    participants: Annotated[int, typer.Option(min=1, help="how many bot participants")] = 1,
    operator: Annotated[
        str, typer.Option(help="dove, hawk, best-response, threshold, noisy-…, noisy:NAME:P")
    ] = "best-response",
    url: Annotated[str | None, typer.Option(help="the server (default: settings)")] = None,
    speed: Annotated[float, typer.Option(min=0.01, help="times faster than real time")] = 1.0,
) -> None:
    """Play whole studies with scripted operators (demo data, load, end-to-end checks)."""
    from server.settings import get_settings
    from sim.operators import bot_operator
    from study import StudyError

    settings = get_settings()
    try:
        bot_operator(operator)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--operator") from None
    if speed > settings.max_bot_speed:
        raise typer.BadParameter(
            f"at most {settings.max_bot_speed} (GIVEWAY_MAX_BOT_SPEED)", param_hint="--speed"
        )
    try:
        tokens = create_bot_participants(study, participants, operator)
    except StudyError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    base = (url or settings.base_url).rstrip("/")
    typer.echo(f"{participants} bot(s) playing study {study} at {base} ...", err=True)
    try:
        results = asyncio.run(play_all(base, tokens, operator, speed))
    except BotError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    for i, stats in enumerate(results):
        rtt = statistics.median(stats.ack_ms) if stats.ack_ms else float("nan")
        typer.echo(
            f"bot {i}: {stats.runs} runs, {stats.decisions} decisions, "
            f"ack p50 {rtt:.1f} ms, completion code {stats.completion_code}"
        )


def register(app: typer.Typer) -> None:
    app.command("bots")(bots)
