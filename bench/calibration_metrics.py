"""Figures of seeded crossings and the issue-11 targets they are judged against.

Pure functions on what a run records: ``EpisodeEnd.metrics`` and the decision rows of
``sim.run_episode`` (13 features + label + conflict index). No simulation here, so the
figures can be checked on hand-built data.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

FLAT_TOLERANCE = 1e-6  # |RCC - RCD| below this counts as RCC = RCD
OPERATORS = ("hawk", "dove", "best-response")
DENSE = ("b", "c")


def hawk_dove_shaped(row: Mapping[str, Any]) -> bool:
    """The robot's costs make a Hawk-Dove game: RDC < RCC and RCD < RDD.

    Against a yielding opponent the robot gains by going on; against one who goes on it
    gains by yielding (costs: lower is better).
    """
    return bool(row["RDC"] < row["RCC"] and row["RCD"] < row["RDD"])


def flat_c_row(row: Mapping[str, Any], tolerance: float = FLAT_TOLERANCE) -> bool:
    """The robot's C row does not depend on the opponent's move (RCC = RCD)."""
    return abs(float(row["RCC"]) - float(row["RCD"])) <= tolerance


def share(flags: Iterable[bool]) -> float | None:
    values = list(flags)
    return sum(values) / len(values) if values else None


def game_figures(rows: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    """Shares over a run's games: Hawk-Dove shaped, conflicts holding one, RCC = RCD, D moves."""
    by_conflict: dict[int, bool] = {}
    for row in rows:
        c = int(row["conflict_index"])
        by_conflict[c] = by_conflict.get(c, False) or hawk_dove_shaped(row)
    return {
        "hd_games": share(hawk_dove_shaped(r) for r in rows),
        "hd_conflicts": share(by_conflict.values()),
        "flat_c": share(flat_c_row(r) for r in rows),
        "d_moves": share(r["label"] == "D" for r in rows),
    }


def conflict_figures(games_per_conflict: Sequence[int], cap: int) -> dict[str, float | None]:
    """Games per conflict: median, share of single-game and of capped conflicts."""
    games = list(games_per_conflict)
    return {
        "games_median": float(statistics.median(games)) if games else None,
        "single_game": share(g == 1 for g in games),
        "capped": share(g >= cap for g in games),
    }


def run_figures(
    metrics: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], cap: int
) -> dict[str, Any]:
    """Every figure of one crossing."""
    conflicts = int(metrics["conflicts"])
    social = float(metrics["social_cost"])
    figures: dict[str, Any] = {
        "goal": metrics["outcome"] == "goal",
        "mission_time": float(metrics["mission_time_s"]),
        "time_delay": float(metrics["time_delay_s"]),
        "social_per_crossing": social,
        "social_per_conflict": social / conflicts if conflicts else None,
        "contacts": int(metrics["contacts"]),
        "conflicts": conflicts,
    }
    figures.update(conflict_figures(metrics["games_per_conflict"], cap))
    figures.update(game_figures(rows))
    return figures


def cross_checks(metrics: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Where the world's own game counts (if it reports them) differ from the recorded rows'."""
    counts = {
        "decisions": len(rows),
        "robot_d": sum(r["label"] == "D" for r in rows),
        "hawk_dove_games": sum(hawk_dove_shaped(r) for r in rows),
        "flat_c_row_games": sum(flat_c_row(r) for r in rows),
        "conflicts_with_hawk_dove": len({r["conflict_index"] for r in rows if hawk_dove_shaped(r)}),
    }
    return [
        f"{key}: world {metrics[key]}, rows {mine}"
        for key, mine in counts.items()
        if key in metrics and int(metrics[key]) != mine
    ]


MEDIAN_FIGURES = (
    "mission_time",
    "time_delay",
    "social_per_crossing",
    "social_per_conflict",
    "contacts",
    "conflicts",
    "games_median",
    "single_game",
    "capped",
    "hd_games",
    "hd_conflicts",
    "flat_c",
    "d_moves",
)


def summarise(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Medians over seeds (runs without a value, e.g. no conflict, are left out)."""
    summary: dict[str, Any] = {
        "runs": len(runs),
        "goal": sum(bool(r["goal"]) for r in runs),
        "contacts_total": sum(int(r["contacts"]) for r in runs),
    }
    for name in MEDIAN_FIGURES:
        values = [float(r[name]) for r in runs if r[name] is not None]
        summary[name] = statistics.median(values) if values else None
    return summary


@dataclass(frozen=True)
class Target:
    """One line of the issue's targets, judged on the medians."""

    scenario: str
    operator: str  # the row of the table it is shown on
    name: str  # short, for the verdict column
    text: str  # the target with the measured figures
    ok: bool | None  # None: not measurable (a figure is missing)


def _lt(*values: float | None) -> bool | None:
    if any(v is None for v in values):
        return None
    return all(a < b for a, b in zip(values[:-1], values[1:], strict=True))  # type: ignore[operator]


def _in(value: float | None, lo: float, hi: float) -> bool | None:
    return None if value is None else lo <= value <= hi


def _f(value: float | None, fmt: str = ".1f") -> str:
    return "—" if value is None else format(value, fmt)


def scenario_targets(scenario: str, s: Mapping[str, Mapping[str, Any]]) -> list[Target]:
    """Targets of one scenario; ``s`` maps operator to its summary."""
    h, d, b = s.get("hawk"), s.get("dove"), s.get("best-response")
    out: list[Target] = []
    if h and d and b:
        for key, label in (
            ("social_per_crossing", "social/crossing"),
            ("social_per_conflict", "social/conflict"),
        ):
            out.append(
                Target(
                    scenario,
                    "best-response",
                    f"{label} order",
                    f"{label} dove < best-response < hawk "
                    f"({_f(d[key])} < {_f(b[key])} < {_f(h[key])})",
                    _lt(d[key], b[key], h[key]),
                )
            )
        m = "mission_time"
        out.append(
            Target(
                scenario,
                "best-response",
                "mission time order",
                f"mission time hawk < best-response < dove "
                f"({_f(h[m])} < {_f(b[m])} < {_f(d[m])} s)",
                _lt(h[m], b[m], d[m]),
            )
        )
    if d:
        out.append(
            Target(
                scenario,
                "dove",
                "goal/contacts",
                f"dove reaches the goal in >= 9/10 and touches nobody (goal {d['goal']}/"
                f"{d['runs']}, {d['contacts_total']} contacts in all)",
                d["goal"] >= 0.9 * d["runs"] and d["contacts_total"] == 0,
            )
        )
    if scenario in DENSE and h:
        out.append(
            Target(
                scenario,
                "hawk",
                "delay",
                f"hawk's time delay >= 2 s ({_f(h['time_delay'])} s)",
                None if h["time_delay"] is None else h["time_delay"] >= 2.0,
            )
        )
    if scenario in DENSE and b:
        out.extend(dense_best_response_targets(scenario, b))
    return out


def dense_best_response_targets(scenario: str, b: Mapping[str, Any]) -> list[Target]:
    def pct(v: float | None) -> str:
        return _f(None if v is None else 100 * v, ".0f") + " %"

    def at_most(v: float | None, limit: float) -> bool | None:
        return None if v is None else v <= limit

    def at_least(v: float | None, limit: float) -> bool | None:
        return None if v is None else v >= limit

    t = "best-response"
    return [
        Target(
            scenario,
            t,
            "conflicts",
            f"8-14 conflicts/crossing ({_f(b['conflicts'])})",
            _in(b["conflicts"], 8, 14),
        ),
        Target(
            scenario,
            t,
            "games",
            f"2-4 games/conflict ({_f(b['games_median'])})",
            _in(b["games_median"], 2, 4),
        ),
        Target(
            scenario,
            t,
            "single-game",
            f"<= 20 % single-game conflicts ({pct(b['single_game'])})",
            at_most(b["single_game"], 0.2),
        ),
        Target(
            scenario,
            t,
            "capped",
            f"<= 10 % capped conflicts ({pct(b['capped'])})",
            at_most(b["capped"], 0.1),
        ),
        Target(
            scenario,
            t,
            "HD games",
            f">= 25 % Hawk-Dove games ({pct(b['hd_games'])})",
            at_least(b["hd_games"], 0.25),
        ),
        Target(
            scenario,
            t,
            "HD conflicts",
            f">= 50 % conflicts holding one ({pct(b['hd_conflicts'])})",
            at_least(b["hd_conflicts"], 0.5),
        ),
    ]


def urgency_targets(summaries: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[Target]:
    """Best-response plays D more often when urgent: a > d, b > c."""
    out = []
    for urgent, calm in (("a", "d"), ("b", "c")):
        u = summaries.get(urgent, {}).get("best-response")
        c = summaries.get(calm, {}).get("best-response")
        if u and c:
            out.append(
                Target(
                    urgent,
                    "best-response",
                    f"D share {urgent} > {calm}",
                    f"best-response plays D more in {urgent} than in {calm} "
                    f"({_f(u['d_moves'], '.2f')} > {_f(c['d_moves'], '.2f')})",
                    _lt(c["d_moves"], u["d_moves"]),
                )
            )
    return out


def all_targets(summaries: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[Target]:
    out = [t for sc in sorted(summaries) for t in scenario_targets(sc, summaries[sc])]
    return out + urgency_targets(summaries)


def verdict(targets: Iterable[Target]) -> str:
    """'ok' when every target passes; otherwise the short names of the misses."""
    items = list(targets)
    if not items:
        return ""
    misses = [t.name for t in items if t.ok is False]
    unknown = [t.name for t in items if t.ok is None]
    if not misses and not unknown:
        return "ok"
    parts = (["miss: " + ", ".join(misses)] if misses else []) + (
        ["n/a: " + ", ".join(unknown)] if unknown else []
    )
    return "; ".join(parts)
