"""``giveway reproduce``: the paper's method end to end, with scripted operators."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

console = Console()
_NAMES = {"svm": "SVM", "rf": "Random forest", "neat": "NEAT"}


class Family(StrEnum):
    """The scripted operators standing in for the participants."""

    perceptual = "perceptual"
    paper_like = "paper-like"


def _percent(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f} %"


def table4(report: dict[str, Any]) -> Table:
    """Table 4 of this run beside the paper's, one row per model and source."""
    table = report["table4"]
    out = Table(title="Table 4: accuracy per scenario (this run vs paper)")
    out.add_column("model")
    out.add_column("source")
    scenarios = [s for s in "abcd" if s in table["scenarios"]]
    for s in scenarios:
        unseen = " (unseen)" if s in table["unseen"] else ""
        out.add_column(f"scene {s}{unseen}\nn={table['n'][s]}", justify="right")
    for model in ("svm", "rf", "neat"):
        run = [_percent(table["accuracy"][model][s]) for s in scenarios]
        paper = [_percent(table["paper"][model][s]) for s in scenarios]
        out.add_row(_NAMES[model], "this run (scripted)", *run)
        out.add_row("", "paper (humans)", *paper, style="dim")
    return out


def lopo_and_ceiling(report: dict[str, Any]) -> Table:
    """Leave one participant out, and scenario c against the operators' consistency."""
    lopo, ceiling = report["lopo"]["models"], report["ceiling"]["pooled"]
    out = Table(title=f"Leave one participant out; scenario c (n={ceiling['n']})")
    for column in ("model", "leave one out", "paper 10-fold CV", "scene c", "paper scene c"):
        out.add_column(column, justify="right")
    for model in ("svm", "rf", "neat"):
        paper_cv = report["lopo"]["paper_cv"].get(model)
        out.add_row(
            _NAMES[model],
            _percent(lopo[model]["accuracy"]),
            _percent(paper_cv),
            _percent(ceiling["learners"][model]),
            _percent(report["ceiling"]["paper_table4"][model]),
        )
    if "rf_scene" in ceiling["learners"]:
        out.add_row("RF on the scene cues", "", "", _percent(ceiling["learners"]["rf_scene"]), "")
    out.add_row("operators' consistency", "", "", _percent(ceiling["consistency"]), "")
    out.add_row("their most likely move", "", "", _percent(ceiling["most_likely_move"]), "")
    return out


def reproduce_command(
    out: Annotated[Path, typer.Option(help="Output directory for report.html, report.json, …")],
    participants: Annotated[
        int, typer.Option(min=1, help="Scripted participants standing in for the paper's 12.")
    ] = 12,
    seed: Annotated[int, typer.Option(help="Seed of the operators, crossings and learners.")] = 0,
    quick: Annotated[
        bool, typer.Option(help="A first look: fewer crossings, a small, short NEAT run.")
    ] = False,
    jobs: Annotated[
        int, typer.Option(min=1, help="Worker processes for crossings and NEAT regimes.")
    ] = 1,
    operators: Annotated[
        Family,
        typer.Option(
            help="perceptual: decide from what the page shows; paper-like: from five features."
        ),
    ] = Family.perceptual,
) -> None:
    """Run the paper's protocol with scripted bot operators and write a report."""
    from learners.reproduce import ReproduceConfig, reproduce

    preset = ReproduceConfig.quick_look if quick else ReproduceConfig.paper
    config = preset(participants=participants, seed=seed, operators=operators.value)
    columns = (TextColumn("{task.description}"), BarColumn(), TaskProgressColumn())
    with Progress(*columns, TimeElapsedColumn(), console=console) as bar:
        task = bar.add_task("starting", total=1.0)

        def progress(fraction: float, message: str) -> None:
            bar.update(task, completed=fraction, description=message)

        try:
            report = reproduce(out, config, jobs=jobs, progress=progress)
        except ValueError as error:
            console.print(f"[red]error:[/red] {error}")
            raise typer.Exit(code=1) from error
        bar.update(task, completed=1.0, description="done")
    console.print(table4(report))
    console.print(lopo_and_ceiling(report))
    console.print(f"report: {out / 'report.html'} and {out / 'report.json'}")


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce_command)
