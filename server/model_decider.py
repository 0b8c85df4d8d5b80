"""The model condition in the run loop: a trained model decides, the participant watches.

When a study's condition is *model* (``study.conditions``), the WebSocket loop gets a
:class:`ModelDecider` for the run.  At each game the decider asks the model for its move
(off the event loop) and

- without overrides: tells the page ``{"type": "model_decision", "decision_index",
  "move", "operator"}``, commits the move (``decided_by = "model"``, the model's name as
  ``operator``), acknowledges it and lets the world go on — no prompt is shown;
- with overrides allowed: sends the usual ``decision_request`` plus ``model_move`` and
  ``override_window_s``; a decision the participant sends within the window is stored as
  theirs, otherwise the model's move is committed when the window closes.

The model is loaded once per (model, directory) and kept for later runs.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import anyio
import anyio.to_thread
from sqlalchemy.orm import Session, sessionmaker

from sim.features import DecisionRequest
from study.conditions import condition_of
from study.errors import DecisionConflict, InvalidStudy, NotFound, NotPending, WrongGame
from study.model_registry import get_model
from study.plan import get_run

if TYPE_CHECKING:
    from server.session_loop import RunSession

log = logging.getLogger(__name__)

OVERRIDE_WINDOW_S = 3.0  # how long a participant may override the model's move
MODEL_CACHE = 4  # loaded models kept in memory
_models: OrderedDict[tuple[int, str], Any] = OrderedDict()
_models_lock = threading.Lock()


def _operator(model_id: int, artifact_path: str) -> Any:
    from learners.operator import ModelOperator

    key = (model_id, artifact_path)
    with _models_lock:
        if key in _models:
            _models.move_to_end(key)
            return _models[key]
    operator = ModelOperator.load(artifact_path)
    with _models_lock:
        _models[key] = operator
        while len(_models) > MODEL_CACHE:
            _models.popitem(last=False)
    return operator


@dataclass
class ModelDecider:
    """Decides the games of one connection's run with a trained model."""

    operator: Any  # sim.operators.Operator: decide(request) -> "C" | "D"
    model_id: int
    allow_override: bool
    window_s: float = OVERRIDE_WINDOW_S
    _due: tuple[DecisionRequest, str, float] | None = field(default=None, repr=False)
    _wake: anyio.Event = field(default_factory=anyio.Event, repr=False)

    @property
    def name(self) -> str:
        return str(getattr(self.operator, "name", f"model:{self.model_id}"))

    async def announce(
        self, run: RunSession, request: DecisionRequest, snapshot: dict[str, Any]
    ) -> bool:
        """Handle a game's announcement (the loop sends nothing else); always True."""
        from server.live_runs import snapshot_hash
        from server.session_loop import decision_request_message

        move = await anyio.to_thread.run_sync(self.operator.decide, request)
        if self.allow_override:
            run_index = int(run.config.run_info.get("index", 0))
            reveal = run.handle.decided_by == "bot"
            message = json.loads(
                decision_request_message(request, snapshot_hash(snapshot), run_index, reveal=reveal)
            )
            message.update(model_move=move, override_window_s=self.window_s, operator=self.name)
            await run.ws.send_text(json.dumps(message))
            due = time.monotonic() + self.window_s
        else:
            notice = {
                "type": "model_decision",
                "decision_index": request.decision_index,
                "move": move,
                "operator": self.name,
            }
            await run.ws.send_text(json.dumps(notice))
            due = time.monotonic()
        self._due = (request, move, due)
        self._wake.set()
        return True

    async def drive(self, run: RunSession) -> None:
        """Commit the model's move of each game when it is due (runs beside the loop)."""
        while True:
            if self._due is None:
                await self._wake.wait()
                self._wake = anyio.Event()
                continue
            request, move, due = self._due
            delay = due - time.monotonic()
            if delay > 0:
                with anyio.move_on_after(delay):
                    await self._wake.wait()
                    self._wake = anyio.Event()
                continue
            self._due = None
            if run.handle.announced is request:  # nobody overrode it meanwhile
                await self._commit(run, request, move)

    async def _commit(self, run: RunSession, request: DecisionRequest, move: str) -> None:
        handle = run.handle
        try:
            await handle.call(
                handle.live.submit,
                request.decision_index,
                move,
                decided_by="model",
                operator=self.name[:100],
            )
        except (DecisionConflict, NotPending, WrongGame):
            return  # the participant's override got there first
        if handle.announced is request:
            handle.announced = None
        ack = {"type": "ack", "decision_index": request.decision_index, "decided_by": "model"}
        await run.ws.send_text(json.dumps(ack))
        run.resume.set()


def load_decider(factory: sessionmaker[Session], run_id: int) -> ModelDecider | None:
    """The decider of run ``run_id``'s study, or None when the participant decides.

    A model condition without a usable model (none active, or its files are gone) falls
    back to the participant deciding, with a warning in the log.
    """
    with factory() as session:
        try:
            run = get_run(session, run_id=run_id)
            condition = condition_of(session, study_id=run.study_id)
            if not condition.model_decides or condition.model_id is None:
                return None
            model = get_model(session, model_id=condition.model_id)
        except (InvalidStudy, NotFound) as error:
            log.warning("run %s: model condition without a model (%s); the person decides",
                        run_id, error)  # fmt: skip
            return None
        model_id, path, override = model.id, model.artifact_path, condition.allow_override
    try:
        operator = _operator(model_id, path)
    except (OSError, ValueError) as error:
        log.warning("run %s: model %s cannot be loaded (%s); the person decides",
                    run_id, model_id, error)  # fmt: skip
        return None
    return ModelDecider(operator=operator, model_id=model_id, allow_override=override)
