"""A trained model beside the people: it drives the robot, or it replays their situations.

:func:`simulate_model` lets a model decide every game of fresh seeded crossings and sums up
mission time, time delay, social cost, contacts and games per conflict, beside the same
figures of the stored runs (:func:`stored_run_figures`).  :func:`agreement` rebuilds each
stored run by replay (DESIGN §2.1) and, at every stored decision, asks the model for its
move on the very same ``DecisionRequest``: how often it chose as the person did.

Both report through ``progress(fraction, message)``, between runs; a callback that raises
stops them there.
"""

from __future__ import annotations

import hashlib
import statistics
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from sim import DecisionRequest, EpisodeEnd, Operator, World, run_episode, scenario_config
from sim.features import FEATURE_NAMES
from study.filters import run_conditions
from study.models import Decision, Run

Progress = Callable[[float, str], None]
SEED_LIMIT = 2**31
FIGURES = ("mission_time_s", "time_delay_s", "social_cost", "contacts", "conflicts", "decisions")


def simulation_seed(base: int, scenario: str, index: int) -> int:
    """The seed of the ``index``-th simulated run of ``scenario``: sha256, below 2**31."""
    text = f"giveway/simulate/{base}/{scenario}/{index}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") % SEED_LIMIT


def _spread(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "sd": None}
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return {"mean": float(statistics.fmean(values)), "sd": float(sd)}


def summarise(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Means and SDs of a group of runs' metrics (``world.metrics()`` plus move counts)."""
    games = [int(g) for run in runs for g in run.get("games_per_conflict") or ()]
    moves = sum(int(run.get("moves", 0)) for run in runs)
    cooperate = sum(int(run.get("cooperate", 0)) for run in runs)
    summary: dict[str, Any] = {
        "n_runs": len(runs),
        "goal_rate": (
            float(np.mean([run.get("outcome") == "goal" for run in runs])) if runs else None
        ),
    }
    for name in FIGURES:
        summary[name] = _spread([float(run[name]) for run in runs if run.get(name) is not None])
    summary["games_per_conflict"] = {**_spread(games), "n_conflicts": len(games)}
    summary["cooperation_rate"] = cooperate / moves if moves else None
    return summary


def simulate_model(
    operator: Operator,
    scenarios: Sequence[str],
    *,
    runs_per_scenario: int,
    seed: int = 0,
    overrides: dict[str, dict[str, Any]] | None = None,
    progress: Progress | None = None,
) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """``operator`` decides every game of ``runs_per_scenario`` crossings per scenario.

    ``overrides`` maps a scenario to its ``scenario_config`` keyword overrides.  Returns
    the per-run metrics (with the operator's move counts) and a summary per scenario.
    """
    total = len(scenarios) * runs_per_scenario
    runs: list[dict[str, Any]] = []
    for scenario in scenarios:
        config = scenario_config(scenario, **(overrides or {}).get(scenario, {}))
        for index in range(runs_per_scenario):
            run_seed = simulation_seed(seed, scenario, index)
            metrics, rows = run_episode(config, run_seed, operator, decided_by="model")
            labels = Counter(row["label"] for row in rows)
            runs.append({**metrics, "moves": len(rows), "cooperate": labels["C"]})
            if progress is not None:
                progress(
                    len(runs) / total,
                    f"scenario {scenario}: run {index + 1}/{runs_per_scenario} · "
                    f"{metrics['outcome']} in {metrics['mission_time_s']:.0f} s",
                )
    by_scenario = {s: summarise([r for r in runs if r["scenario"] == s]) for s in scenarios}
    return runs, by_scenario


def _run_sources(session: Session, run_ids: Sequence[int]) -> dict[int, tuple[str, int, int]]:
    """Per run: (who decided, most often; moves; C moves)."""
    counts: dict[int, Counter[tuple[str, str]]] = defaultdict(Counter)
    rows = session.execute(
        select(Decision.run_id, Decision.decided_by, Decision.label, func.count())
        .where(Decision.run_id.in_(run_ids))
        .group_by(Decision.run_id, Decision.decided_by, Decision.label)
    )
    for run_id, decided_by, label, n in rows:
        counts[run_id][(decided_by, label)] += int(n)
    sources = {}
    for run_id, counter in counts.items():
        by_decider: Counter[str] = Counter()
        for (decided_by, _), n in counter.items():
            by_decider[decided_by] += n
        cooperate = sum(n for (_, label), n in counter.items() if label == "C")
        sources[run_id] = (by_decider.most_common(1)[0][0], sum(counter.values()), cooperate)
    return sources


def stored_run_figures(
    session: Session, *, scenarios: Sequence[str], study_id: int | None = None
) -> dict[str, dict[str, dict[str, Any]]]:
    """Summaries of the finished, non-practice stored runs: {who decided: {scenario: …}}.

    A run's decider is who made most of its decisions (human, bot or model); a run without
    any decision counts for the decider of its participant's other runs.
    """
    query = select(Run.id, Run.participant_id, Run.scenario, Run.metrics).where(
        Run.status == "finished", Run.is_practice.is_(False), Run.scenario.in_(scenarios)
    )
    if study_id is not None:
        query = query.where(Run.study_id == study_id)
    stored = session.execute(query.order_by(Run.id)).all()
    sources = _run_sources(session, [row.id for row in stored])
    by_participant = {
        stored_row.participant_id: sources[stored_row.id][0]
        for stored_row in stored
        if stored_row.id in sources
    }
    groups: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for row in stored:
        decider, moves, cooperate = sources.get(
            row.id, (by_participant.get(row.participant_id, "unknown"), 0, 0)
        )
        groups[decider][row.scenario].append(
            {**(row.metrics or {}), "moves": moves, "cooperate": cooperate}
        )
    return {
        decider: {s: summarise(by_scenario[s]) for s in scenarios if by_scenario[s]}
        for decider, by_scenario in sorted(groups.items())
    }


def _stored_runs(
    session: Session,
    *,
    study_id: int | None,
    scenario: str | None,
    participant_id: int | None,
    decided_by: str | None,
    include_practice: bool,
    max_runs: int | None,
) -> list[Run]:
    query = select(Run).where(
        Run.id.in_(select(Decision.run_id).where(*_decider_filter(decided_by)).distinct())
    )
    query = query.where(
        *run_conditions(
            study_id=study_id,
            scenario=scenario,
            participant_id=participant_id,
            include_practice=include_practice,
        )
    ).order_by(Run.id)
    if max_runs is not None:
        query = query.limit(max_runs)
    return list(session.scalars(query))


def _decider_filter(decided_by: str | None) -> Iterable[Any]:
    return () if decided_by is None else (Decision.decided_by == decided_by,)


class _Tally:
    def __init__(self) -> None:
        self.n = 0
        self.agree = 0
        self.confusion = np.zeros((2, 2), dtype=np.int64)  # rows: stored C/D, cols: model C/D

    def add(self, stored: str, chosen: str) -> None:
        self.n += 1
        self.agree += stored == chosen
        self.confusion["CD".index(stored), "CD".index(chosen)] += 1

    def to_json(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "agree": self.agree,
            "agreement": self.agree / self.n if self.n else None,
            "confusion": {
                "labels": ["C", "D"],
                "rows": "stored",
                "columns": "model",
                "matrix": self.confusion.tolist(),
            },
        }


def _replay_requests(run: Run, labels: Sequence[str]) -> tuple[list[DecisionRequest], str | None]:
    """The requests of a stored run, rebuilt by replaying its moves; (requests, problem)."""
    config = scenario_config(run.scenario, **(run.config_overrides or {}))
    world = World(config).reset(seed=run.seed)
    requests: list[DecisionRequest] = []
    for index, label in enumerate(labels):
        event = world.advance()
        if isinstance(event, EpisodeEnd) or event is None:
            return requests, f"the replay ended after {index} of {len(labels)} decisions"
        if event.decision_index != index:
            return requests, f"the replay asked decision {event.decision_index}, not {index}"
        requests.append(event)
        world.decide(label)
    return requests, None


def agreement(
    session: Session,
    model: Any,
    *,
    study_id: int | None = None,
    scenario: str | None = None,
    participant_id: int | None = None,
    decided_by: str | None = None,
    include_practice: bool = False,
    max_runs: int | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """How often ``model`` (``predict`` on rows of the 13 features) chose as stored runs did.

    Each matching run is rebuilt from (scenario, overrides, seed, moves); at each of its
    stored decisions (those of ``decided_by``, if given) the model's move on the replayed
    request is compared with the stored move, and the replayed features with the stored
    ones (``replay.max_feature_diff`` is 0.0 when the replay is exact).
    """
    runs = _stored_runs(
        session,
        study_id=study_id,
        scenario=scenario,
        participant_id=participant_id,
        decided_by=decided_by,
        include_practice=include_practice,
        max_runs=max_runs,
    )
    overall = _Tally()
    tallies: dict[str, dict[str, _Tally]] = {
        "scenario": defaultdict(_Tally),
        "participant": defaultdict(_Tally),
        "decided_by": defaultdict(_Tally),
    }
    replay: dict[str, Any] = {"runs": 0, "decisions": 0, "max_feature_diff": 0.0, "problems": []}
    for done, run in enumerate(runs, start=1):
        stored = list(
            session.scalars(
                select(Decision).where(Decision.run_id == run.id).order_by(Decision.decision_index)
            )
        )
        session.commit()  # end the read transaction: a replay may take a while
        requests, problem = _replay_requests(run, [d.label for d in stored])
        if problem is not None:
            replay["problems"].append({"run": run.id, "problem": problem})
        pairs = [
            (d, r)
            for d, r in zip(stored, requests, strict=False)
            if decided_by is None or d.decided_by == decided_by
        ]
        if pairs:
            X = np.array([r.feature_vector() for _, r in pairs], dtype=np.float64)
            kept = np.array([[d.features()[n] for n in FEATURE_NAMES] for d, _ in pairs])
            diff = float(np.max(np.abs(X - kept)))
            replay["max_feature_diff"] = max(replay["max_feature_diff"], diff)
            for (decision, _), chosen in zip(pairs, model.predict(X), strict=True):
                move = str(chosen)
                overall.add(decision.label, move)
                tallies["scenario"][run.scenario].add(decision.label, move)
                tallies["participant"][str(run.participant_id)].add(decision.label, move)
                tallies["decided_by"][decision.decided_by].add(decision.label, move)
        replay["runs"] += 1
        replay["decisions"] += len(pairs)
        if progress is not None:
            progress(done / len(runs), f"replayed run {run.id} ({done}/{len(runs)})")
    return {
        "overall": overall.to_json(),
        **{
            f"by_{key}": {name: t.to_json() for name, t in sorted(groups.items())}
            for key, groups in tallies.items()
        },
        "replay": replay,
    }
