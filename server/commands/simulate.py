"""``giveway simulate``: headless crossings with a scripted or trained operator."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from sim import FEATURE_NAMES, DecisionRequest, EpisodeEnd, Operator, World, bot_operator
from sim.config import SCENARIOS, scenario_config
from sim.render_svg import render_svg
from sim.runner import decision_row, show_scene

DECISION_COLUMNS = [
    *FEATURE_NAMES,
    "label",
    "scenario",
    "seed",
    "run",
    "conflict_index",
    "game_index",
    "sim_time",
    "n_opponents",
    "decided_by",
    "operator",
]


def load_operator(name: str, seed: int) -> Operator:
    """A bot by name, or ``model:PATH`` for a model trained with ``giveway train``."""
    if name.startswith("model:"):
        from learners.operator import ModelOperator

        return ModelOperator.load(Path(name[len("model:") :]))
    return bot_operator(name, seed)


def play_run(
    world: World, operator: Operator, run: int, svg: Path | None
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    rows: list[dict[str, Any]] = []
    decided_by = "model" if type(operator).__name__ == "ModelOperator" else "bot"
    while True:
        event = world.advance()
        if isinstance(event, EpisodeEnd):
            return event.metrics, rows
        assert isinstance(event, DecisionRequest)
        if svg is not None and not rows:
            title = f"scenario {world.config.scenario} · seed {world.seed} · first micro-conflict"
            svg.write_text(render_svg(world.map_geometry(), world.snapshot(), title=title))
            svg = None
        show_scene(operator, world)
        move = operator.decide(event)
        rows.append(
            {**decision_row(event, move, decided_by), "run": run, "operator": operator.name}
        )
        world.decide(move)


def summary_table(results: list[dict[str, Any]]) -> Table:
    table = Table(title="giveway simulate")
    for column in (
        "seed",
        "outcome",
        "time s",
        "delay s",
        "conflicts",
        "games",
        "social",
        "contacts",
        "decisions",
    ):
        table.add_column(column, justify="right")
    for m in results:
        games = m["games_per_conflict"]
        table.add_row(
            str(m["seed"]),
            m["outcome"],
            f"{m['mission_time_s']:.1f}",
            f"{m['time_delay_s']:.1f}",
            str(m["conflicts"]),
            f"{statistics.median(games):.1f}" if games else "-",
            f"{m['social_cost']:.1f}",
            str(m["contacts"]),
            str(m["decisions"]),
        )
    return table


def simulate(
    scenario: Annotated[str, typer.Option(help="Scenario preset: a, b, c or d.")] = "b",
    operator: Annotated[str, typer.Option(help="Bot name, noisy:NAME:P, or model:DIR.")] = (
        "best-response"
    ),
    runs: Annotated[int, typer.Option(min=1, help="Number of crossings.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of the first run; run k uses seed + k.")] = 0,
    crowd_size: Annotated[int | None, typer.Option(help="Override the crowd size.")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write per-run JSON.")] = None,
    decisions: Annotated[Path | None, typer.Option(help="Write one CSV row per game.")] = None,
    svg: Annotated[Path | None, typer.Option(help="Draw the first micro-conflict.")] = None,
) -> None:
    """Run headless crossings of the market and print a summary."""
    console = Console()
    if scenario not in SCENARIOS:
        raise typer.BadParameter(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    overrides = {} if crowd_size is None else {"crowd_size": crowd_size}
    try:
        config = scenario_config(scenario, **overrides)
        bot = load_operator(operator, 0)  # bots draw per run seed: --seed S --runs 1 is run S
    except (ValueError, FileNotFoundError) as exc:
        raise typer.BadParameter(str(exc)) from None
    results, all_rows = [], []
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task(f"scenario {scenario}", total=runs)
        for k in range(runs):
            world = World(config).reset(seed=seed + k)
            metrics, rows = play_run(world, bot, k, svg if k == 0 else None)
            results.append(metrics)
            all_rows.extend(rows)
            progress.advance(task)
    console.print(summary_table(results))
    console.print("time: mission time; games: median games per conflict; social: social cost")
    if json_out is not None:
        json_out.write_text(json.dumps(results, indent=2))
    if decisions is not None:
        with decisions.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=DECISION_COLUMNS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(all_rows)


def register(app: typer.Typer) -> None:
    app.command()(simulate)
