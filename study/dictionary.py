"""The data dictionary of the decision export: each column's meaning, type and unit.

One source for the JSON form (served beside an export), the Markdown form
(``docs/data-dictionary.md``, regenerated with ``python -m study.dictionary``), the
Parquet field metadata and the ARFF header.  Columns follow ``study.export.EXPORT_COLUMNS``.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Any, Literal

from sim.config import available_scenarios
from sim.features import PAYOFF_NAMES
from study.export import EXPORT_COLUMNS
from study.models import DECIDED_BY, LABELS

Kind = Literal["feature", "label", "context"]
ColumnType = Literal["float", "int", "string", "category"]

COST = "cost"
COST_NOTE = (
    "Costs are in the simulation's cost units, lower is better: a social cost (DESIGN §2.3: "
    "contact 100, inside a personal space up to 10, inside a movement cone up to 5, the "
    "maximum over the game's 1 s look-ahead) plus a mission cost (1 per second of delay for "
    "a non-urgent mission; urgent: M(t) = 20·(exp(t/20 s) − 1), so each second costs more "
    "the later it comes). The payoff of a move is the marginal cost it causes."
)


@dataclass(frozen=True)
class Column:
    """One exported column."""

    name: str
    kind: Kind
    type: ColumnType
    unit: str  # "" for ids, labels and names
    meaning: str
    values: tuple[str, ...] = ()  # the allowed values of a category
    nullable: bool = False

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "type": self.type,
            "unit": self.unit,
            "meaning": self.meaning,
            "values": list(self.values),
            "nullable": self.nullable,
        }


def _payoff(name: str) -> Column:
    who = "robot" if name[0] == "R" else "principal opponent"
    meaning = (
        f"The {who}'s cost of the current game when the robot plays {name[1]} and the "
        f"principal opponent plays {name[2]}: the largest social cost it is charged over the "
        "game's 1 s look-ahead (whoever enters another's zones pays, in proportion to its own "
        "closing speed, so a player standing still pays nothing) plus the mission cost of the "
        "time it loses (hidden from human operators)."
    )
    return Column(name, "feature", "float", COST, meaning)


_OTHER_COLUMNS = (
    Column(
        "Nd",
        "feature",
        "float",
        "pedestrians",
        "Number of pedestrians within d = 3 m of the robot at the start of the micro-conflict.",
    ),
    Column(
        "delta_mission",
        "feature",
        "float",
        COST,
        "The robot's accumulated mission cost M(t_delay) at the start of the micro-conflict.",
    ),
    Column(
        "delta_social",
        "feature",
        "float",
        COST,
        "The predicted social cost of this micro-conflict: the social part of RDD at its "
        "first game.",
    ),
    Column(
        "delta_smax",
        "feature",
        "float",
        COST,
        "The largest social cost the robot was charged while playing the games of any "
        "earlier micro-conflict of this run (0 in the first).",
    ),
    Column(
        "td",
        "feature",
        "float",
        "s",
        "The robot's accumulated time delay against its free-path schedule at the start of "
        "the micro-conflict.",
    ),
    Column(
        "label",
        "label",
        "category",
        "",
        "The robot's move in this game, the class to learn: C = cooperate (give way: stop or "
        "step aside for the game), D = defect (go on along the planned path).",
        values=LABELS,
    ),
    Column("study", "context", "int", "", "Id of the study."),
    Column(
        "participant",
        "context",
        "int",
        "",
        "Id of the participant (their link token is never exported).",
    ),
    Column("run", "context", "int", "", "Id of the run: one crossing of the market."),
    Column(
        "scenario",
        "context",
        "category",
        "",
        "Scenario of the run (paper §6): a sparse crowd, urgent; b dense, urgent; c dense, "
        "non-urgent; d sparse, non-urgent.",
    ),
    Column(
        "seed",
        "context",
        "int",
        "",
        "Seed of the run's world; with the run's moves in order it replays the run exactly.",
    ),
    Column(
        "conflict_index",
        "context",
        "int",
        "",
        "0-based index of the micro-conflict within its run.",
    ),
    Column(
        "game_index",
        "context",
        "int",
        "",
        "0-based index of the game within its micro-conflict.",
    ),
    Column(
        "sim_time",
        "context",
        "float",
        "s",
        "Simulated time since the start of the run when the game was asked.",
    ),
    Column(
        "n_opponents",
        "context",
        "int",
        "pedestrians",
        "Pedestrians in conflict with the robot in this game; the O payoffs are those of the "
        "principal one (the largest social cost of (D, D)).",
    ),
    Column(
        "decided_by",
        "context",
        "category",
        "",
        "Who chose the move: human (a participant at the keyboard), model (a trained "
        "learner) or bot (a scripted operator).",
        values=DECIDED_BY,
    ),
    Column(
        "reaction_time_ms",
        "context",
        "float",
        "ms",
        "For a human: time from the prompt being shown to the key press, measured in the "
        "page. Empty for models and bots.",
        nullable=True,
    ),
    Column(
        "operator",
        "context",
        "string",
        "",
        "Name of the bot or model that decided (e.g. noisy-best-response). Empty for humans.",
        nullable=True,
    ),
    Column(
        "participant_label",
        "context",
        "string",
        "",
        "The participant's label: the panel's participant id from the open link (the "
        "study's panel_param, e.g. PROLIFIC_PID) or a label given to a single-use link. "
        "Empty when none was given.",
        nullable=True,
    ),
)


def columns() -> tuple[Column, ...]:
    """Every exported column, in ``EXPORT_COLUMNS`` order (scenarios: those sim ships)."""
    payoffs = tuple(_payoff(name) for name in PAYOFF_NAMES)
    scenarios = tuple(available_scenarios())
    result = tuple(
        Column(c.name, c.kind, c.type, c.unit, c.meaning, scenarios, c.nullable)
        if c.name == "scenario"
        else c
        for c in payoffs + _OTHER_COLUMNS
    )
    if tuple(c.name for c in result) != EXPORT_COLUMNS:  # keep in step with the export
        raise RuntimeError("the data dictionary does not match EXPORT_COLUMNS")
    return result


def dictionary_json() -> dict[str, Any]:
    """The dictionary as a JSON-ready object: a note on costs and one entry per column."""
    return {"cost_units": COST_NOTE, "columns": [c.to_json() for c in columns()]}


# The exports' defence against spreadsheet formulas (study/cell_text.py).
TEXT_CELLS_NOTE = (
    "## Text cells\n\n"
    "`participant_label` and `operator` are text from outside (a panel ID, a bot's name). "
    "A spreadsheet runs a cell that begins with `=`, `+`, `-` or `@` as a formula, and a "
    "leading tab or carriage return can hide one; so in the CSV, JSON Lines and ARFF "
    "exports such a value is written with a `'` in front (`=HYPERLINK(…)` becomes "
    "`'=HYPERLINK(…)`, a label `-7` becomes `'-7`). Strip one leading `'` to get the "
    "stored value back. Parquet, read by programs rather than spreadsheets, keeps the value "
    "as stored. Labels are at most 200 printable characters (control characters and "
    "invalid Unicode are refused when a link is made)."
)


def dictionary_markdown() -> str:
    """The dictionary as a Markdown page (what ``docs/data-dictionary.md`` holds)."""
    lines = [
        "# Data dictionary of the decision export",
        "",
        "<!-- generated by `python -m study.dictionary > docs/data-dictionary.md`; edit "
        "study/dictionary.py instead -->",
        "",
        "One row per game the robot played. The same columns, in this order, in every format "
        "(CSV, JSON Lines, Parquet, ARFF); an empty cell (CSV), `null` (JSON), a null "
        "(Parquet) or `?` (ARFF) is a missing value. The 13 features are those of the "
        "paper's Table 1 (DESIGN §2.6); C is the move that gives way (stop or step aside "
        "for the game), D the one that goes on along the planned path.",
        "",
        COST_NOTE,
        "",
        "| column | kind | type | unit | meaning |",
        "|---|---|---|---|---|",
    ]
    for c in columns():
        kind = c.type + (" {" + ", ".join(c.values) + "}" if c.values else "")
        kind += ", may be empty" if c.nullable else ""
        lines.append(f"| `{c.name}` | {c.kind} | {kind} | {c.unit} | {c.meaning} |")
    lines += ["", TEXT_CELLS_NOTE]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Print the dictionary: Markdown, or JSON with ``--json``."""
    args = sys.argv[1:] if argv is None else argv
    if "--json" in args:
        sys.stdout.write(json.dumps(dictionary_json(), indent=2, ensure_ascii=False) + "\n")
    else:
        sys.stdout.write(dictionary_markdown())


if __name__ == "__main__":
    main()
