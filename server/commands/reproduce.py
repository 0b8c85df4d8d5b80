"""``giveway reproduce``: the paper's method end to end, with scripted operators."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

console = Console()
_NAMES = {"svm": "SVM", "rf": "Random forest", "neat": "NEAT"}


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
) -> None:
    """Run the paper's protocol with paper-like bot operators and write a report."""
    from learners.reproduce import ReproduceConfig, reproduce

    preset = ReproduceConfig.quick_look if quick else ReproduceConfig.paper
    config = preset(participants=participants, seed=seed)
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
    console.print(f"report: {out / 'report.html'} and {out / 'report.json'}")


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce_command)
