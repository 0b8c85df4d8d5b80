"""Access control, route by route, over the app's whole route table.

Every route is either public (listed in ``PUBLIC``) or listed in ``PROTECTED`` with the
least role it needs; a route in neither fails the test, so a new route cannot ship
without a decision about who may call it.  Each protected route is then called by
nobody (401), a bad token (401), a participant of another study (403), the experimenter
who owns the study in the path (403 on admin actions), an experimenter it is shared with
(403 where only the owner may act), an experimenter it is not shared with (403 on every
route of that study) and an admin.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from fastapi.routing import APIWebSocketRoute
from fastapi.testclient import TestClient
from starlette.routing import Mount

import study
from server.app import create_app
from server.settings import Settings
from study.accounts import create_user
from study.jobs import create_job
from study.model_registry import register_model
from study.ownership import add_collaborator
from study.tokens import create_api_token, list_api_tokens

# Reached without an account: pages, the participant's own API (its token is in the path),
# the login itself and the schema.
PUBLIC = {
    ("GET", "/"),
    ("GET", "/p/{token}"),
    ("GET", "/favicon.ico"),
    ("GET", "/o/{token}"),
    ("GET", "/login"),
    ("GET", "/admin"),
    ("GET", "/api/health"),
    ("GET", "/api/participant/{token}"),
    ("POST", "/api/participant/{token}/consent"),
    ("POST", "/api/auth/login"),
    ("GET", "/api/openapi.json"),
    ("GET", "/api/docs"),
    ("GET", "/docs/oauth2-redirect"),  # FastAPI puts it there whatever docs_url is
    ("GET", "/redoc"),
    ("WS", "/ws/run/{token}"),  # the participant's token; tests/server/test_run_socket.py
}

# The least role each route needs: "user" (any account), "reader"/"manager" (experimenters
# and admins), "admin", or "actor" (users, and a participant for their own things);
# "study": the study's owner, its collaborators and admins; "sharer": its owner and admins.
PROTECTED: dict[tuple[str, str], str] = {
    ("POST", "/api/auth/logout"): "user",
    ("GET", "/api/auth/me"): "actor",
    ("GET", "/api/studies"): "reader",
    ("POST", "/api/studies"): "manager",
    ("GET", "/api/studies/{study_id}"): "study",
    ("PUT", "/api/studies/{study_id}"): "study",
    ("POST", "/api/studies/{study_id}/close"): "study",
    ("POST", "/api/studies/{study_id}/reopen"): "study",
    ("POST", "/api/studies/{study_id}/links"): "study",
    ("POST", "/api/studies/{study_id}/open-link"): "study",
    ("DELETE", "/api/studies/{study_id}/open-link"): "study",
    ("PUT", "/api/studies/{study_id}/condition"): "admin",
    ("GET", "/api/studies/{study_id}/monitor"): "study",
    ("GET", "/api/studies/{study_id}/stats"): "study",
    ("GET", "/api/studies/{study_id}/export"): "study",
    ("GET", "/api/dictionary"): "reader",
    ("GET", "/api/runs/{run_id}/replay"): "study",
    ("POST", "/api/studies/{study_id}/bots"): "admin",
    ("POST", "/api/studies/{study_id}/participants/{participant_id}/release"): "study",
    ("GET", "/api/studies/{study_id}/collaborators"): "study",
    ("POST", "/api/studies/{study_id}/collaborators"): "sharer",
    ("DELETE", "/api/studies/{study_id}/collaborators/{user_id}"): "sharer",
    ("GET", "/api/users"): "admin",
    ("POST", "/api/users"): "admin",
    ("PATCH", "/api/users/{user_id}"): "admin",
    ("GET", "/api/tokens"): "user",
    ("POST", "/api/tokens"): "user",
    ("POST", "/api/tokens/{token_id}/revoke"): "user",
    ("POST", "/api/jobs"): "admin",
    ("GET", "/api/jobs"): "admin",
    ("GET", "/api/jobs/{job_id}"): "admin",
    ("POST", "/api/jobs/{job_id}/cancel"): "admin",
    ("GET", "/api/jobs/{job_id}/figures"): "admin",
    ("GET", "/api/jobs/{job_id}/figures/{name}"): "admin",
    ("GET", "/api/models"): "admin",
    ("GET", "/api/models/{model_id}"): "admin",
    ("POST", "/api/models/{model_id}/activate"): "admin",
}
PASSWORD = "correct horse battery"


def route_table(app: Any) -> set[tuple[str, str]]:
    """(method, path) of every route, those of included routers too ("WS" for sockets)."""
    import fastapi.routing

    # FastAPI >= 0.16x keeps included routers as one entry each; this flattens them.
    flatten = getattr(fastapi.routing, "iter_route_contexts", None)
    routes = list(flatten(app.routes)) if flatten else list(app.routes)
    found = set()
    for route in routes:
        original = getattr(route, "original_route", route)
        if isinstance(original, Mount):
            continue  # /static: files only
        if isinstance(original, APIWebSocketRoute):
            found.add(("WS", route.path))
            continue
        found.update((m, route.path) for m in (route.methods or set()) - {"HEAD"})
    return found


@dataclass
class World:
    client: TestClient
    ids: dict[str, Any]
    headers: dict[str, dict[str, str]]


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[World]:
    root: Path = tmp_path_factory.mktemp("access")
    settings = Settings(data_dir=root / "data", database_url=f"sqlite:///{root / 'g.sqlite3'}")
    with TestClient(create_app(settings)) as client:
        factory = client.app.state.session_factory  # type: ignore[attr-defined]
        with factory() as session:
            users = {
                role: create_user(
                    session, email=f"{role}@example.org", password=PASSWORD, role=role
                )
                for role in ("experimenter", "admin")
            }
            for name in ("collaborator", "stranger"):
                users[name] = create_user(
                    session, email=f"{name}@example.org", password=PASSWORD, role="experimenter"
                )
            headers = {
                role: {"Authorization": f"Bearer {create_api_token(session, user=u, name='t')}"}
                for role, u in users.items()
            }
            spare = create_api_token(session, user=users["admin"], name="to revoke")
            mine, other = (
                study.create_study(session, name=name, scenarios=["a"], practice=False)
                for name in ("mine", "other")
            )
            other.owner_id = users["experimenter"].id  # "experimenter" owns the study in paths
            session.commit()
            add_collaborator(
                session, study_id=other.id, email="collaborator@example.org", by=users["admin"]
            )
            [(me, my_token)] = study.create_participants(session, study_id=mine.id, n=1)
            [(them, _)] = study.create_participants(session, study_id=other.id, n=1)
            [my_run] = study.participant_runs(session, participant=me)
            [their_run] = study.participant_runs(session, participant=them)
            model = register_model(
                session, name="m", learner="rf", artifact_path=root, metrics={},
                dataset_fingerprint="0" * 64,
            )  # fmt: skip
            job = create_job(session, kind="score", params={"model_id": model.id})
            tokens = list_api_tokens(session, user_id=users["admin"].id)
            ids = {
                "study_id": other.id,  # the participant below is not in this study
                "run_id": their_run.id,
                "my_study_id": mine.id,
                "my_run_id": my_run.id,
                "job_id": job.id,
                "model_id": model.id,
                "user_id": users["admin"].id,  # PATCH: no change; unshare: not shared, a no-op
                "participant_id": them.id,
                "token_id": tokens[-1].id,
                "name": "rf_oob.svg",
            }
            del spare
        headers["participant"] = {"Authorization": f"Bearer {my_token}"}
        headers["nobody"] = {}
        headers["bad token"] = {"Authorization": "Bearer gwt_not-a-token"}
        yield World(client, ids, headers)


# Bodies that pass validation where the answer depends on who asks after it.
BODIES = {("POST", "/api/studies/{study_id}/collaborators"): {"email": "admin@example.org"}}


def call(world: World, method: str, path: str, who: str, **ids: Any) -> Any:
    values = {**world.ids, **ids}
    url = re.sub(r"\{(\w+)\}", lambda m: str(values[m.group(1)]), path)
    body: dict[str, Any] | None = {} if method in ("POST", "PUT", "PATCH") else None
    body = BODIES.get((method, path), body)
    return world.client.request(method, url, headers=world.headers[who], json=body)


def test_every_route_is_public_or_guarded(world: World) -> None:
    table = route_table(world.client.app)
    unknown = table - PUBLIC - set(PROTECTED)
    assert not unknown, f"routes with no access rule in this test: {sorted(unknown)}"
    assert not (set(PROTECTED) | PUBLIC) - table, "rules for routes that no longer exist"


@pytest.mark.parametrize(("method", "path"), sorted(PROTECTED), ids=lambda v: str(v))
def test_protected_route(world: World, method: str, path: str) -> None:
    level = PROTECTED[(method, path)]
    for who in ("nobody", "bad token"):
        response = call(world, method, path, who)
        assert response.status_code == 401, (who, response.text)
        assert response.headers.get("www-authenticate") == "Bearer"
    response = call(world, method, path, "participant")
    if path == "/api/auth/me":
        assert response.status_code == 200 and "participant" in response.json()
    else:  # another study's data, or an account's action
        assert response.status_code == 403, response.text
    allowed = {
        "experimenter": level != "admin",  # the owner of the study in the path
        "collaborator": level not in ("admin", "sharer"),
        "stranger": level not in ("admin", "sharer", "study"),
        "admin": True,
    }
    for who, may in allowed.items():
        response = call(world, method, path, who)
        if may:
            assert response.status_code not in (401, 403), (who, response.text)
            assert response.status_code < 500, (who, response.text)
        else:
            assert response.status_code == 403, (who, response.text)


def test_experimenters_list_only_their_own_and_shared_studies(world: World) -> None:
    def names(who: str) -> list[str]:
        response = call(world, "GET", "/api/studies", who)
        assert response.status_code == 200
        return sorted(s["name"] for s in response.json()["studies"] if s["name"] in NAMES)

    assert names("experimenter") == ["other"]  # owner
    assert names("collaborator") == ["other"]  # shared with them
    assert names("stranger") == []
    assert names("admin") == ["mine", "other"]  # "mine" has no owner: admins only


NAMES = ("mine", "other")


def test_the_owner_shares_and_unshares_a_study(world: World) -> None:
    path = "/api/studies/{study_id}/collaborators"
    added = world.client.post(
        path.format(study_id=world.ids["study_id"]),
        headers=world.headers["experimenter"], json={"email": "stranger@example.org"},
    )  # fmt: skip
    assert added.status_code == 201, added.text
    assert call(world, "GET", "/api/studies/{study_id}/monitor", "stranger").status_code == 200
    listed = call(world, "GET", path, "collaborator").json()
    assert listed["owner"]["email"] == "experimenter@example.org"
    assert "stranger@example.org" in [u["email"] for u in listed["collaborators"]]
    removed = call(world, "DELETE", path + "/{user_id}", "experimenter", user_id=added.json()["id"])
    assert removed.status_code == 200
    assert call(world, "GET", "/api/studies/{study_id}/monitor", "stranger").status_code == 403
    unknown = world.client.post(
        path.format(study_id=world.ids["study_id"]),
        headers=world.headers["experimenter"], json={"email": "nobody@example.org"},
    )  # fmt: skip
    assert unknown.status_code == 404


def test_a_participant_reaches_their_own_run_and_study_only(world: World) -> None:
    own = {"study_id": world.ids["my_study_id"], "run_id": world.ids["my_run_id"]}
    replay = call(world, "GET", "/api/runs/{run_id}/replay?frame_every_s=0", "participant", **own)
    assert replay.status_code == 200 and replay.json()["run"]["id"] == own["run_id"]
    assert call(world, "GET", "/api/studies/{study_id}", "participant", **own).status_code == 200
    for path in ("/monitor", "/stats", "/export"):
        response = call(world, "GET", "/api/studies/{study_id}" + path, "participant", **own)
        assert response.status_code == 403, path  # not even their own study's data
    other = call(world, "GET", "/api/runs/{run_id}/replay", "participant")
    assert other.status_code == 403
