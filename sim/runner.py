"""Headless crossings and exact replays of recorded ones."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sim.config import WorldConfig
from sim.features import FEATURE_NAMES, DecisionRequest
from sim.operators import Operator
from sim.world import EpisodeEnd, World


def decision_row(request: DecisionRequest, move: str, decided_by: str) -> dict[str, Any]:
    """One dataset row: the 13 features, the label and the context the sim knows."""
    row: dict[str, Any] = {name: request.features[name] for name in FEATURE_NAMES}
    row.update(
        label=move,
        scenario=request.scenario,
        seed=request.seed,
        conflict_index=request.conflict_index,
        game_index=request.game_index,
        sim_time=request.sim_time,
        n_opponents=request.n_opponents,
        decided_by=decided_by,
    )
    return row


def show_scene(operator: Operator, world: World) -> None:
    """Show the prompt's snapshot to an operator that watches the page (``see``)."""
    see = getattr(operator, "see", None)
    if see is not None:
        see(world.snapshot())


def run_episode(
    config: WorldConfig, seed: int, operator: Operator, decided_by: str = "bot"
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Run one crossing with ``operator`` deciding every game; (metrics, decision rows)."""
    world = World(config).reset(seed=seed)
    rows: list[dict[str, Any]] = []
    while True:
        event = world.advance()
        if isinstance(event, EpisodeEnd):
            return event.metrics, rows
        assert isinstance(event, DecisionRequest)
        show_scene(operator, world)
        move = operator.decide(event)
        rows.append(decision_row(event, move, decided_by))
        world.decide(move)


def replay(config: WorldConfig, seed: int, moves: Sequence[str]) -> World:
    """Rebuild a world exactly by replaying recorded moves; it is left just after the last."""
    world = World(config).reset(seed=seed)
    for k, move in enumerate(moves):
        event = world.advance()
        if not isinstance(event, DecisionRequest):
            raise ValueError(f"the run ended after {k} decisions; {len(moves)} were given")
        world.decide(move)
    return world
