"""A live run: the run's World, driven step by step, with every move committed first.

``LiveRun.open`` rebuilds the world from what is stored — scenario, overrides, seed and
the moves so far — by deterministic replay, so a run resumes exactly where it was after
a reload or a server restart.  ``submit`` commits a decision in its own transaction and
only then lets the world resume; the caller acknowledges after ``submit`` returns.

Several server processes: a LiveRun driven by a server carries that process's ``lease``
(study/leases.py); its writes (decisions, the run's end) are refused with ``LeaseLost``
once another process has taken the run over.

Threads: a LiveRun wraps one pymunk space, which is not thread-safe.  Use it from one
thread at a time (e.g. a per-run worker, or ``asyncio.to_thread`` calls that are awaited
one after the other); an internal lock serialises calls that overlap anyway.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from sqlalchemy import inspect
from sqlalchemy.orm import Session

from sim import EpisodeEnd, World, WorldConfig, replay, scenario_config
from sim.features import MOVES, DecisionRequest
from study.decisions import get_decision, record_decision
from study.errors import DecisionConflict, InvalidDecision, NotPending, RunFinished, WrongGame
from study.leases import Lease
from study.models import RUN_DONE_STATUSES, Decision, Run
from study.plan import abort_run, finish_run, get_run, run_moves, start_run

Event = DecisionRequest | EpisodeEnd | None
SessionFactory = Callable[[], Session]


class LiveRun:
    """One run's world plus its storage: advance, submit moves, draw."""

    def __init__(
        self,
        session_factory: SessionFactory,
        run: Run,
        config: WorldConfig,
        world: World,
        applied: int,
    ) -> None:
        self._sessions = session_factory
        self._lock = threading.Lock()
        self.run_id = run.id
        self.participant_id = run.participant_id
        self.study_id = run.study_id
        self.position = run.position
        self.scenario = run.scenario
        self.seed = run.seed
        self.is_practice = run.is_practice
        self.config = config
        self._world = world
        self._applied = applied  # moves applied to the world = next decision_index
        self._end: EpisodeEnd | None = None
        # The server process's lease (study/leases.py); every write is fenced by it.
        self.lease: Lease | None = None

    @classmethod
    def open(cls, session_factory: SessionFactory, run_id: int) -> LiveRun:
        """Rebuild run ``run_id`` from its stored seed and moves and mark it running.

        Raises :class:`NotFound` for an unknown run and :class:`RunFinished` for one that
        is finished or aborted.
        """
        with session_factory() as session:
            run = get_run(session, run_id=run_id)
            if run.status in RUN_DONE_STATUSES:
                raise RunFinished(f"run {run_id} is {run.status}")
            moves = run_moves(session, run_id=run_id)
            run = start_run(session, run_id=run_id)
            session.refresh(run)
        config = scenario_config(run.scenario, **(run.config_overrides or {}))
        world = replay(config, run.seed, moves) if moves else World(config).reset(seed=run.seed)
        return cls(session_factory, run, config, world, applied=len(moves))

    @property
    def world(self) -> World:
        return self._world

    @property
    def pending(self) -> DecisionRequest | None:
        """The game waiting for the robot's move, or None."""
        return self._world.pending

    @property
    def done(self) -> bool:
        """True once the episode has ended (and the run was stored as finished)."""
        return self._end is not None

    @property
    def decisions_applied(self) -> int:
        """Moves applied to the world so far (the next game's decision_index)."""
        return self._applied

    def advance(self, max_steps: int | None = None) -> Event:
        """Step the world: a DecisionRequest, an EpisodeEnd, or None if max_steps ran out.

        While a game is pending it is returned again without stepping.  At the end of the
        episode the run is stored as finished with ``world.metrics()``; later calls return
        the same EpisodeEnd.
        """
        with self._lock:
            if self._end is not None:
                return self._end
            if self._world.pending is not None:
                return self._world.pending
            event = self._world.advance(max_steps=max_steps)
            if isinstance(event, EpisodeEnd):
                metrics = {**self._world.metrics(), "outcome": event.outcome}
                with self._sessions() as session:
                    self._fence(session)
                    finish_run(session, run_id=self.run_id, metrics=metrics)
                self._end = event
            return event

    def submit(
        self,
        decision_index: int,
        move: str,
        *,
        decided_by: str = "human",
        operator: str | None = None,
        reaction_time_ms: float | None = None,
    ) -> Decision:
        """Commit the move for the pending game ``decision_index``, then apply it.

        Resubmitting a game that was already applied returns its stored decision without
        touching the world (:class:`DecisionConflict` if the move differs).  Raises
        :class:`InvalidDecision` for a bad move, :class:`RunFinished` after the episode,
        :class:`NotPending` when no game waits, :class:`WrongGame` for another game.
        """
        if move not in MOVES:
            raise InvalidDecision(f"move must be 'C' or 'D', got {move!r}")
        with self._lock:
            pending = self._world.pending
            if pending is not None and pending.decision_index == decision_index:
                decision = self._record(pending, move, decided_by, operator, reaction_time_ms)
                self._world.decide(decision.label)
                self._applied += 1
                return decision
            if 0 <= decision_index < self._applied:
                return self._stored(decision_index, move)
            if self._end is not None or self._world.done:
                raise RunFinished(f"run {self.run_id} has ended")
            if pending is None:
                raise NotPending(f"no game of run {self.run_id} waits for a move")
            raise WrongGame(
                f"decision {decision_index} submitted, but the pending game of run "
                f"{self.run_id} is decision {pending.decision_index}"
            )

    def abort(self, reason: str = "") -> None:
        """Store the run as aborted (the participant moves on to the next run)."""
        with self._lock, self._sessions() as session:
            self._fence(session)
            abort_run(session, run_id=self.run_id, reason=reason)

    def snapshot(self) -> dict[str, Any]:
        """The world's JSON-ready state for drawing (docs/contracts.md)."""
        with self._lock:
            return self._world.snapshot()

    def frame_view(self) -> dict[str, Any]:
        """What a live frame needs (``World.frame_view``): cheaper than a snapshot."""
        with self._lock:
            return self._world.frame_view()

    def map_geometry(self) -> dict[str, Any]:
        """The static map, JSON-ready (sent once to the browser)."""
        with self._lock:
            return self._world.map_geometry()

    def _record(
        self,
        request: DecisionRequest,
        move: str,
        decided_by: str,
        operator: str | None,
        reaction_time_ms: float | None,
    ) -> Decision:
        with self._sessions() as session:
            decision, _ = record_decision(
                session,
                run_id=self.run_id,
                request=request,
                move=move,
                decided_by=decided_by,
                operator=operator,
                reaction_time_ms=reaction_time_ms,
                fence=self._fence,
            )
            if inspect(decision).expired_attributes:  # a factory with expire_on_commit
                session.refresh(decision)
            return decision

    def _fence(self, session: Session) -> None:
        """Refuse to write unless this process still holds the run (LeaseLost)."""
        if self.lease is not None:
            self.lease.fence(session)

    def _stored(self, decision_index: int, move: str) -> Decision:
        with self._sessions() as session:
            stored = get_decision(session, run_id=self.run_id, decision_index=decision_index)
        if stored is None:  # applied by replay, so stored; only a deleted row gets here
            raise NotPending(f"decision {decision_index} of run {self.run_id} is not stored")
        if stored.label != move:
            raise DecisionConflict(
                f"game {decision_index} of run {self.run_id} was already decided "
                f"{stored.label!r}; {move!r} is refused"
            )
        return stored
