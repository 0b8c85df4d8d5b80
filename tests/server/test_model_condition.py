"""The model condition over the run WebSocket: the model decides while the participant
watches, or the participant overrides within the window."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from fastapi.testclient import TestClient
from sklearn.dummy import DummyClassifier
from sqlalchemy.orm import Session, sessionmaker

from learners.models import save_model
from sim.features import FEATURE_NAMES
from study.conditions import set_condition
from study.model_registry import activate_model, register_model
from tests.server.conftest import MakeStudy

Stored = Callable[[], list[tuple[Any, ...]]]


def always(move: str, directory: Path, sessions: sessionmaker[Session]) -> int:
    """A registered, active model that always plays ``move``; its id."""
    estimator = DummyClassifier(strategy="constant", constant=move)
    estimator.fit(np.zeros((2, len(FEATURE_NAMES))), ["C", "D"])
    path = save_model(estimator, directory, learner="rf", metrics={}, dataset_fingerprint="0")
    with sessions() as session:
        model = register_model(
            session, name=f"always {move}", learner="rf", artifact_path=path, metrics={},
            dataset_fingerprint="0",
        )  # fmt: skip
        activate_model(session, model_id=model.id)
        return model.id


def play(client: TestClient, token: str, answer: str | None) -> list[dict[str, Any]]:
    """Plays the participant's run; answers every prompt with ``answer`` (None: watch)."""
    assert client.post(f"/api/participant/{token}/consent").status_code == 200
    seen = []
    with client.websocket_connect(f"/ws/run/{token}") as ws:
        ws.send_json({"type": "speed", "speed": 20})  # a bot participant may hurry
        while True:
            message = ws.receive_json()
            if message["type"] == "frame":
                continue
            seen.append(message)
            if message["type"] == "decision_request" and answer is not None:
                ws.send_json(
                    {
                        "type": "decision",
                        "decision_index": message["decision_index"],
                        "move": answer,
                    }
                )
            if message["type"] == "run_end":
                return seen


def test_the_model_decides_and_the_participant_watches(
    client: TestClient, make_study: MakeStudy, sessions: sessionmaker[Session], stored: Stored,
    tmp_path: Path,
) -> None:  # fmt: skip
    model_id = always("C", tmp_path / "model", sessions)
    links = make_study(bots=True)
    with sessions() as session:
        set_condition(session, study_id=links.study_id, decider="model")
    seen = play(client, links.tokens[0], answer=None)
    notices = [m for m in seen if m["type"] == "model_decision"]
    assert notices and not [m for m in seen if m["type"] == "decision_request"]
    assert {m["move"] for m in notices} == {"C"}
    rows = stored()
    assert len(rows) == len(notices)
    assert all(label == "C" and by == "model" and rt is None for _, _, label, by, rt in rows)
    acks = [m for m in seen if m["type"] == "ack"]
    assert [a["decision_index"] for a in acks] == [m["decision_index"] for m in notices]
    assert model_id


def test_with_overrides_the_participants_move_wins(
    client: TestClient, make_study: MakeStudy, sessions: sessionmaker[Session], stored: Stored,
    tmp_path: Path,
) -> None:  # fmt: skip
    model_id = always("C", tmp_path / "model", sessions)
    links = make_study(bots=True)
    with sessions() as session:
        set_condition(
            session, study_id=links.study_id, decider="model", model_id=model_id,
            allow_override=True,
        )  # fmt: skip
    seen = play(client, links.tokens[0], answer="D")
    requests = [m for m in seen if m["type"] == "decision_request"]
    assert requests and all(r["model_move"] == "C" for r in requests)
    rows = stored()
    assert len(rows) == len(requests)
    assert all(label == "D" and by == "bot" for _, _, label, by, _ in rows)


def test_without_overrides_a_participants_move_is_refused(
    client: TestClient, make_study: MakeStudy, sessions: sessionmaker[Session], stored: Stored,
    tmp_path: Path,
) -> None:  # fmt: skip
    always("C", tmp_path / "model", sessions)
    links = make_study(bots=True)
    with sessions() as session:
        set_condition(session, study_id=links.study_id, decider="model")
    token = links.tokens[0]
    assert client.get(f"/api/participant/{token}").json()["study"]["condition"] == "model"
    assert client.post(f"/api/participant/{token}/consent").status_code == 200
    errors, notices = [], []
    with client.websocket_connect(f"/ws/run/{token}") as ws:
        ws.send_json({"type": "speed", "speed": 20})
        while True:
            message = ws.receive_json()
            if message["type"] == "model_decision":
                notices.append(message)
                # Try to slip a move in before the model's is committed.
                ws.send_json({"type": "decision", "decision_index": message["decision_index"],
                              "move": "D"})  # fmt: skip
            elif message["type"] == "error":
                errors.append(message)
            elif message["type"] == "run_end":
                break
    assert notices and len(errors) == len(notices)
    assert {e["code"] for e in errors} == {"forbidden"}
    assert all(label == "C" and by == "model" for _, _, label, by, _ in stored())
