"""``giveway bots``: bot participants play a study through the real HTTP + WebSocket path.

The command first checks that the server at ``--url`` answers, then creates
``--participants`` new participants of the study directly in the database (so it runs
where the server's database is reachable) with the ``is_bot`` flag, labelled
``bot-<operator>-<n>``: the server treats them as bots (``decided_by = "bot"``, speed-up
allowed, the full decision request revealed to their operator). Then each one plays its
whole study against the server, concurrently. Bots that could not play a single game
(the server went away) are deleted again, so no empty participant is left behind.
"""

from __future__ import annotations

import asyncio
import secrets
import statistics
from typing import Annotated

import typer

from server.bot_client import BotError, BotParticipant, BotStats


def create_bot_participants(study_id: int, n: int, operator: str) -> list[tuple[int, str]]:
    """``n`` new bot participants of ``study_id``; returns their (id, link token)."""
    from server.settings import get_settings
    from study import create_participants, make_engine, make_session_factory, upgrade

    url = get_settings().resolved_database_url
    upgrade(url)
    engine = make_engine(url)
    batch = secrets.token_hex(3)  # labels stay unique across several `giveway bots` calls
    labels = [f"bot-{operator}-{batch}-{i}" for i in range(n)]
    try:
        with make_session_factory(engine)() as session:
            created = create_participants(
                session, study_id=study_id, n=n, external_labels=labels, is_bot=True
            )
            return [(participant.id, token) for participant, token in created]
    finally:
        engine.dispose()


def remove_unplayed(participant_ids: list[int]) -> int:
    """Delete those of the bots that recorded no decision; how many went."""
    from server.settings import get_settings
    from study import make_engine, make_session_factory
    from study.participants import delete_unplayed_participants

    engine = make_engine(get_settings().resolved_database_url)
    try:
        with make_session_factory(engine)() as session:
            return delete_unplayed_participants(session, participant_ids=participant_ids)
    finally:
        engine.dispose()


def server_answers(base: str) -> str | None:
    """None if ``base``'s /api/health answers, else why not."""
    import httpx

    try:
        response = httpx.get(f"{base}/api/health", timeout=10)
    except httpx.HTTPError as exc:
        return f"the server at {base} is unreachable ({exc})"
    return None if response.status_code == 200 else f"{base}/api/health: {response.status_code}"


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
    base = (url or settings.base_url).rstrip("/")
    problem = server_answers(base)
    if problem:
        typer.echo(f"error: {problem}; no bot participant was made", err=True)
        raise typer.Exit(1)
    try:
        made = create_bot_participants(study, participants, operator)
    except StudyError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    typer.echo(f"{participants} bot(s) playing study {study} at {base} ...", err=True)
    try:
        results = asyncio.run(play_all(base, [token for _, token in made], operator, speed))
    except (BotError, OSError) as exc:
        removed = remove_unplayed([pid for pid, _ in made])
        typer.echo(f"error: {exc} ({removed} bot(s) without a decision removed)", err=True)
        raise typer.Exit(1) from None
    for i, stats in enumerate(results):
        rtt = statistics.median(stats.ack_ms) if stats.ack_ms else float("nan")
        typer.echo(
            f"bot {i}: {stats.runs} runs, {stats.decisions} decisions, "
            f"ack p50 {rtt:.1f} ms, completion code {stats.completion_code}"
        )


def register(app: typer.Typer) -> None:
    app.command("bots")(bots)
