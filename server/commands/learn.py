"""``giveway train`` and ``giveway score``: the learners of the paper from the command line."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

console = Console()


class Learner(StrEnum):
    rf = "rf"
    svm = "svm"
    neat = "neat"
    all = "all"


class SvmSearch(StrEnum):
    auto = "auto"
    exhaustive = "exhaustive"
    halving = "halving"


class Regime(StrEnum):
    complexification = "complexification"
    simplification = "simplification"
    blended = "blended"
    all = "all"


def _percent(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f} %"


def scenario_rich_table(table: dict[str, Any], title: str) -> Table:
    """The paper's Table 4 layout: one row per model, one column per scenario."""
    out = Table(title=title)
    out.add_column("model")
    for scenario in table["scenarios"]:
        unseen = " (unseen)" if scenario in table["unseen"] else ""
        out.add_column(f"scene {scenario}{unseen}\nn={table['n'][scenario]}", justify="right")
    out.add_column("overall", justify="right")
    for model, accuracy in table["accuracy"].items():
        cells = [_percent(accuracy[s]) for s in table["scenarios"]]
        out.add_row(model, *cells, _percent(table["overall"][model]))
    return out


def _fail(error: Exception) -> typer.Exit:
    console.print(f"[red]error:[/red] {error}")
    return typer.Exit(code=1)


def train_command(
    data: Annotated[Path, typer.Option(help="Decisions table (CSV, Parquet or JSONL).")],
    out: Annotated[Path, typer.Option(help="Output directory for models, report and figures.")],
    learner: Annotated[Learner, typer.Option(help="Which learner to train.")] = Learner.all,
    regime: Annotated[Regime, typer.Option(help="NEAT regime (Table 3), or all.")] = Regime.all,
    population: Annotated[int, typer.Option(min=2, help="NEAT population size.")] = 500,
    generations: Annotated[int, typer.Option(min=1, help="NEAT generations.")] = 150,
    seed: Annotated[int, typer.Option(help="Seed of the split, folds, forests and NEAT.")] = 0,
    jobs: Annotated[
        int | None,
        typer.Option(
            help="Threads for the forests, the SVM grid, the CV folds and NEAT "
            "(default: GIVEWAY_TRAIN_JOBS, else every core; -1: every core)."
        ),
    ] = None,
    svm_search: Annotated[
        SvmSearch,
        typer.Option(
            help="SVM grid search: the paper's exhaustive grid up to 1,000 rows and "
            "successive halving above (auto), or either always."
        ),
    ] = SvmSearch.auto,
    cluster: Annotated[
        str | None,
        typer.Option(
            help="dask.distributed scheduler to run the grid, forests and folds on "
            "(default: GIVEWAY_CLUSTER_URL; '' for none)."
        ),
    ] = None,
    train_scenarios: Annotated[
        str, typer.Option(help="Comma-separated scenarios to train on; the rest are unseen.")
    ] = "a,b,d",
    test_fraction: Annotated[
        float, typer.Option(min=0.0, max=0.95, help="Share of training-scenario rows held out.")
    ] = 0.3,
    cv_folds: Annotated[int, typer.Option(min=2, help="Folds of the cross-validations.")] = 10,
    nested: Annotated[
        bool, typer.Option(help="Repeat model selection inside each CV fold.")
    ] = False,
    figures: Annotated[bool, typer.Option(help="Draw the report's figures (SVG and PNG).")] = True,
) -> None:
    """Train the paper's decision makers on a decisions table; write models and a report."""
    from learners.training import train

    scenarios = tuple(s.strip() for s in train_scenarios.split(",") if s.strip())
    columns = (TextColumn("{task.description}"), BarColumn(), TaskProgressColumn())
    with Progress(*columns, TimeElapsedColumn(), console=console) as bar:
        task = bar.add_task("starting", total=1.0)

        def progress(fraction: float, message: str) -> None:
            bar.update(task, completed=fraction, description=message)

        try:
            report = train(
                data,
                learner.value,
                out_dir=out,
                regime=regime.value,
                population=population,
                generations=generations,
                seed=seed,
                n_jobs=jobs,
                cluster_url=cluster,
                svm_search=svm_search.value,
                train_scenarios=scenarios,
                test_fraction=test_fraction,
                cv_folds=cv_folds,
                nested=nested,
                figures=figures,
                progress=progress,
            )
        except (ValueError, OSError) as error:
            raise _fail(error) from error
    cv = Table(title="cross-validation on the training decisions")
    for column in ("model", "accuracy", "folds", "selection"):
        cv.add_column(column)
    for model, result in report["cv"].items():
        cv.add_row(
            model, _percent(result["accuracy"]), str(result["n_splits"]), result["selection"]
        )
    if report["cv"]:
        console.print(cv)
    console.print(scenario_rich_table(report["scenario_table"], "held-out decisions per scenario"))
    for model, path in report["models"].items():
        console.print(f"{model}: {path}")
    console.print(f"report: {out / 'report.json'}")


def score_command(
    model: Annotated[Path, typer.Option(help="A model directory written by giveway train.")],
    data: Annotated[Path, typer.Option(help="Decisions table to score the model on.")],
) -> None:
    """Print a trained model's accuracy on each scenario of a decisions table."""
    from learners.training import score

    try:
        table = score(model, data)
    except (ValueError, FileNotFoundError) as error:
        raise _fail(error) from error
    console.print(scenario_rich_table(table, f"{table['learner']} · {table['model']}"))


def register(app: typer.Typer) -> None:
    app.command("train")(train_command)
    app.command("score")(score_command)
