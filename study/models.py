"""The study's tables as SQLAlchemy 2 typed ORM classes.

Tables are created only by the Alembic migrations (``migrations/versions``); a test checks
that the migrated schema equals this metadata.  Jobs and models come later.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
    false,
)
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from sim.features import FEATURE_NAMES

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

STUDY_STATUSES = ("open", "closed")
RUN_STATUSES = ("pending", "running", "finished", "aborted")
RUN_DONE_STATUSES = ("finished", "aborted")
DECIDED_BY = ("human", "model", "bot")
LABELS = ("C", "D")
ROLES = ("experimenter", "admin")
DECIDERS = ("human", "model")  # a study's condition: who decides at each game


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend (SQLite drops the zone otherwise)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is not None and value.tzinfo is None:
            raise ValueError("naive datetime; use datetime.now(UTC)")
        if value is not None and dialect.name == "sqlite":
            return value.astimezone(UTC).replace(tzinfo=None)
        return value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


def _one_of(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {datetime: UTCDateTime(), dict[str, Any]: JSON, list[Any]: JSON}


class Study(Base):
    """A study: the order of scenarios, how many runs each, and the texts shown."""

    __tablename__ = "studies"
    __table_args__ = (
        CheckConstraint(_one_of("status", STUDY_STATUSES), name="status"),
        CheckConstraint("runs_per_scenario >= 1", name="runs_per_scenario"),
        CheckConstraint(_one_of("decider", DECIDERS), name="decider"),
        CheckConstraint("idle_reminder_s >= 0", name="idle_reminder_s"),
        CheckConstraint("max_participants >= 1", name="max_participants"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    scenario_order: Mapped[list[Any]] = mapped_column()  # e.g. ["a", "b", "d"]
    runs_per_scenario: Mapped[int] = mapped_column(Integer)
    practice: Mapped[bool] = mapped_column()
    practice_scenario: Mapped[str | None] = mapped_column(String(64))  # None: the first one
    instructions: Mapped[str] = mapped_column(Text, default="")
    consent_text: Mapped[str] = mapped_column(Text, default="")
    # scenario_config overrides: {"*": {...all scenarios...}, "b": {...only b...}}
    crowd_overrides: Mapped[dict[str, Any]] = mapped_column(default=dict)
    status: Mapped[str] = mapped_column(String(16), default="open")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    # The open link /o/<token>: one participant per visit (study.open_links); sha256 only.
    open_token_hash: Mapped[str | None] = mapped_column(String(64), unique=True)
    # Who may see and change it (study.ownership): the owner, the collaborators, admins.
    # None (a study made from the CLI without --owner): admins only.
    owner_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="SET NULL"), index=True
    )
    # At most this many participants (links, open-link visits, bots); None: no cap.
    max_participants: Mapped[int | None] = mapped_column(Integer)
    # Who decides at each game (study.conditions): the participant, or a trained model
    # (decider_model_id; None: the registry's active model) while the participant watches.
    decider: Mapped[str] = mapped_column(String(16), default="human", server_default="human")
    decider_model_id: Mapped[int | None] = mapped_column(
        ForeignKey("models.id", ondelete="SET NULL"), index=True
    )
    allow_override: Mapped[bool] = mapped_column(default=False, server_default=false())
    # Online panels (study.panels): the open link's id parameter, where finished or leaving
    # participants are sent, and when an unanswered prompt shows a reminder (0: never).
    panel_param: Mapped[str] = mapped_column(String(64), default="label", server_default="label")
    completion_url: Mapped[str | None] = mapped_column(String(2000))
    return_url: Mapped[str | None] = mapped_column(String(2000))
    idle_reminder_s: Mapped[int] = mapped_column(Integer, default=30, server_default="30")

    participants: Mapped[list[Participant]] = relationship(
        back_populates="study", order_by="Participant.id", passive_deletes=True
    )


class Participant(Base):
    """One person (or bot) taking a study through a link; only the token's hash is kept."""

    __tablename__ = "participants"

    id: Mapped[int] = mapped_column(primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"), index=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 hex
    external_label: Mapped[str | None] = mapped_column(String(200))  # e.g. a panel ID
    completion_code: Mapped[str | None] = mapped_column(String(32))  # set after the last run
    consented_at: Mapped[datetime | None] = mapped_column()
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_seen_at: Mapped[datetime | None] = mapped_column()
    # A bot (giveway bots, or an admin's API call): decisions stored as decided_by="bot".
    is_bot: Mapped[bool] = mapped_column(default=False, server_default=false())
    # Set when an experimenter releases the participant's open-link label: the next
    # visit with that label takes the participant over (study.open_links).
    released_at: Mapped[datetime | None] = mapped_column()

    study: Mapped[Study] = relationship(back_populates="participants")
    runs: Mapped[list[Run]] = relationship(
        back_populates="participant", order_by="Run.position", passive_deletes=True
    )


class StudyCollaborator(Base):
    """A user the owner shares a study with: they see and change it as the owner does."""

    __tablename__ = "study_collaborators"

    study_id: Mapped[int] = mapped_column(
        ForeignKey("studies.id", ondelete="CASCADE"), primary_key=True
    )
    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True, index=True
    )
    added_at: Mapped[datetime] = mapped_column(default=utcnow)


class Run(Base):
    """One crossing of the market: replayable from (scenario, overrides, seed, decisions)."""

    __tablename__ = "runs"
    __table_args__ = (
        UniqueConstraint("participant_id", "position"),
        CheckConstraint(_one_of("status", RUN_STATUSES), name="status"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id", ondelete="CASCADE"))
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)  # 0-based; 0 is the practice run if any
    scenario: Mapped[str] = mapped_column(String(64))
    # The overrides the world was built with, frozen here so replay never depends on edits
    # to the study.
    config_overrides: Mapped[dict[str, Any]] = mapped_column(default=dict)
    seed: Mapped[int] = mapped_column(Integer)
    is_practice: Mapped[bool] = mapped_column()
    status: Mapped[str] = mapped_column(String(16), default="pending")
    outcome: Mapped[str | None] = mapped_column(String(64))
    metrics: Mapped[dict[str, Any] | None] = mapped_column()
    started_at: Mapped[datetime | None] = mapped_column()
    finished_at: Mapped[datetime | None] = mapped_column()

    participant: Mapped[Participant] = relationship(back_populates="runs")
    decisions: Mapped[list[Decision]] = relationship(
        back_populates="run", order_by="Decision.decision_index", passive_deletes=True
    )


class RunLease(Base):
    """Which server process drives a live run (study/leases.py): one row per run ever played.

    ``generation`` grows by one at every take-over and is never reset (a released lease
    keeps its row with ``holder`` NULL), so a process can tell whether anyone else drove
    the run since it did. ``sim_time`` and ``pending_index`` come with each heartbeat, for
    the monitor of whichever process answers it.
    """

    __tablename__ = "run_leases"

    run_id: Mapped[int] = mapped_column(
        ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True, autoincrement=False
    )
    holder: Mapped[str | None] = mapped_column(String(200))  # None: released
    generation: Mapped[int] = mapped_column(Integer)
    acquired_at: Mapped[datetime] = mapped_column(default=utcnow)
    heartbeat_at: Mapped[datetime] = mapped_column(default=utcnow)
    sim_time: Mapped[float | None] = mapped_column(Float)
    pending_index: Mapped[int | None] = mapped_column(Integer)


class RateBucket(Base):
    """A token bucket of a rate limit, shared by every process of a deployment
    (study/rate_buckets.py): ``tokens`` left at ``updated_at`` (seconds since the epoch)."""

    __tablename__ = "rate_buckets"

    key: Mapped[str] = mapped_column(String(300), primary_key=True)  # limit:address
    tokens: Mapped[float] = mapped_column(Float)
    updated_at: Mapped[float] = mapped_column(Float, index=True)


class MicroConflict(Base):
    """A micro-conflict of a run: a series of games against the same opponent(s)."""

    __tablename__ = "micro_conflicts"
    __table_args__ = (UniqueConstraint("run_id", "conflict_index"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    conflict_index: Mapped[int] = mapped_column(Integer)
    started_at_sim: Mapped[float] = mapped_column(Float)  # s since reset, at its first game
    n_games: Mapped[int] = mapped_column(Integer)  # games decided so far


class Decision(Base):
    """The robot's move in one game, with the 13 features (DESIGN §2.6) and its context."""

    __tablename__ = "decisions"
    __table_args__ = (
        UniqueConstraint("run_id", "decision_index"),
        CheckConstraint(_one_of("label", LABELS), name="label"),
        CheckConstraint(_one_of("decided_by", DECIDED_BY), name="decided_by"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    conflict_id: Mapped[int | None] = mapped_column(
        ForeignKey("micro_conflicts.id", ondelete="SET NULL"), index=True
    )
    decision_index: Mapped[int] = mapped_column(Integer)
    conflict_index: Mapped[int] = mapped_column(Integer)
    game_index: Mapped[int] = mapped_column(Integer)
    sim_time: Mapped[float] = mapped_column(Float)
    n_opponents: Mapped[int] = mapped_column(Integer)
    opponents: Mapped[list[Any]] = mapped_column()  # pedestrian ids, principal first
    RCC: Mapped[float] = mapped_column(Float)
    RCD: Mapped[float] = mapped_column(Float)
    RDC: Mapped[float] = mapped_column(Float)
    RDD: Mapped[float] = mapped_column(Float)
    OCC: Mapped[float] = mapped_column(Float)
    OCD: Mapped[float] = mapped_column(Float)
    ODC: Mapped[float] = mapped_column(Float)
    ODD: Mapped[float] = mapped_column(Float)
    Nd: Mapped[float] = mapped_column(Float)
    delta_mission: Mapped[float] = mapped_column(Float)
    delta_social: Mapped[float] = mapped_column(Float)
    delta_smax: Mapped[float] = mapped_column(Float)
    td: Mapped[float] = mapped_column(Float)
    label: Mapped[str] = mapped_column(String(1))  # the move: C or D
    decided_by: Mapped[str] = mapped_column(String(16))  # human / model / bot
    operator: Mapped[str | None] = mapped_column(String(100))  # bot or model name
    reaction_time_ms: Mapped[float | None] = mapped_column(Float)  # humans only
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    run: Mapped[Run] = relationship(back_populates="decisions")

    def features(self) -> dict[str, float]:
        """The 13 features by name, in ``FEATURE_NAMES`` order."""
        return {name: float(getattr(self, name)) for name in FEATURE_NAMES}


_feature_columns = [c.name for c in Decision.__table__.columns if c.name in FEATURE_NAMES]
if tuple(_feature_columns) != FEATURE_NAMES:  # the columns must follow sim's feature list
    raise RuntimeError(f"decisions feature columns {_feature_columns} != {FEATURE_NAMES}")


class User(Base):
    """An experimenter or an admin; the password is kept only as an argon2id hash."""

    __tablename__ = "users"
    __table_args__ = (CheckConstraint(_one_of("role", ROLES), name="role"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    email: Mapped[str] = mapped_column(String(320), unique=True)  # stored lower-case
    password_hash: Mapped[str] = mapped_column(String(255))  # argon2 PHC string
    role: Mapped[str] = mapped_column(String(16))
    is_active: Mapped[bool] = mapped_column(default=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    password_changed_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_login_at: Mapped[datetime | None] = mapped_column()


class WebSession(Base):
    """A logged-in browser: the session cookie's and the CSRF token's sha256, and expiry."""

    __tablename__ = "web_sessions"

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 hex
    csrf_hash: Mapped[str] = mapped_column(String(64))  # sha256 hex
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(index=True)


class ApiToken(Base):
    """A bearer token for scripts, shown once when made; only its sha256 is kept."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(100))  # what it is for, e.g. "nightly export"
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 hex
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime | None] = mapped_column()  # None: until revoked
    revoked_at: Mapped[datetime | None] = mapped_column()


class LoginAttempt(Base):
    """A failed login, counted per key (sha256 of email and client address) for throttling."""

    __tablename__ = "login_attempts"
    __table_args__ = (Index("ix_login_attempts_key_failed_at", "key", "failed_at"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    key: Mapped[str] = mapped_column(String(64))  # sha256 hex, never the email itself
    failed_at: Mapped[datetime] = mapped_column()


JOB_KINDS = ("train", "score", "simulate", "agreement")
JOB_STATUSES = ("queued", "running", "done", "failed", "cancelled")
JOB_DONE_STATUSES = ("done", "failed", "cancelled")


class Job(Base):
    """Background work run by the task queue's consumer; its state lives here, not in huey.

    queued → running → done | failed | cancelled.  The worker writes ``progress`` (a
    fraction, never decreasing) and ``message``, and a heartbeat; a cancel request sets
    ``cancel_requested``, which the task checks between folds, generations and runs.
    """

    __tablename__ = "jobs"
    __table_args__ = (
        CheckConstraint(_one_of("kind", JOB_KINDS), name="kind"),
        CheckConstraint(_one_of("status", JOB_STATUSES), name="status"),
        CheckConstraint("progress >= 0 AND progress <= 1", name="progress"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))
    params: Mapped[dict[str, Any]] = mapped_column(default=dict)  # validated, defaults filled
    status: Mapped[str] = mapped_column(String(16), default="queued", index=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)  # fraction done, 0..1
    message: Mapped[str] = mapped_column(Text, default="")  # e.g. "generation 37/150 · best 0.78"
    result: Mapped[dict[str, Any] | None] = mapped_column()
    error: Mapped[str | None] = mapped_column(Text)  # why it failed
    cancel_requested: Mapped[bool] = mapped_column(default=False)
    worker_id: Mapped[str | None] = mapped_column(String(200))  # "host:pid" of the consumer
    worker_pid: Mapped[int | None] = mapped_column(Integer)
    heartbeat_at: Mapped[datetime | None] = mapped_column()  # last sign of life of the worker
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column()
    finished_at: Mapped[datetime | None] = mapped_column()


class TrainedModel(Base):
    """A trained decision maker in the registry: its artifact directory and what it scored."""

    __tablename__ = "models"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    learner: Mapped[str] = mapped_column(String(32))  # rf / svm / neat
    artifact_path: Mapped[str] = mapped_column(Text)  # model.pkl + model.json live here
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    dataset_fingerprint: Mapped[str] = mapped_column(String(64))
    details: Mapped[dict[str, Any]] = mapped_column(default=dict)  # regime, seed, versions…
    active: Mapped[bool] = mapped_column(default=False)
    job_id: Mapped[int | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), index=True
    )
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
