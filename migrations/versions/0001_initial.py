"""Studies, participants, runs, micro-conflicts and decisions.

Revision ID: 0001
Revises:
Create Date: 2026-12-12
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# The 13 features of the paper's Table 1, frozen here as they were when this ran.
FEATURES = (
    "RCC", "RCD", "RDC", "RDD", "OCC", "OCD", "ODC", "ODD",
    "Nd", "delta_mission", "delta_social", "delta_smax", "td",
)  # fmt: skip


def _utc() -> sa.DateTime:
    return sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("scenario_order", sa.JSON(), nullable=False),
        sa.Column("runs_per_scenario", sa.Integer(), nullable=False),
        sa.Column("practice", sa.Boolean(), nullable=False),
        sa.Column("practice_scenario", sa.String(length=64), nullable=True),
        sa.Column("instructions", sa.Text(), nullable=False),
        sa.Column("consent_text", sa.Text(), nullable=False),
        sa.Column("crowd_overrides", sa.JSON(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("created_at", _utc(), nullable=False),
        sa.CheckConstraint("status IN ('open', 'closed')", name=op.f("ck_studies_status")),
        sa.CheckConstraint("runs_per_scenario >= 1", name=op.f("ck_studies_runs_per_scenario")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_studies")),
    )
    op.create_table(
        "participants",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("study_id", sa.Integer(), nullable=False),
        sa.Column("token_hash", sa.String(length=64), nullable=False),
        sa.Column("external_label", sa.String(length=200), nullable=True),
        sa.Column("completion_code", sa.String(length=32), nullable=True),
        sa.Column("consented_at", _utc(), nullable=True),
        sa.Column("created_at", _utc(), nullable=False),
        sa.Column("last_seen_at", _utc(), nullable=True),
        sa.ForeignKeyConstraint(
            ["study_id"],
            ["studies.id"],
            name=op.f("fk_participants_study_id_studies"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_participants")),
        sa.UniqueConstraint("token_hash", name=op.f("uq_participants_token_hash")),
    )
    op.create_index(op.f("ix_participants_study_id"), "participants", ["study_id"])
    op.create_table(
        "runs",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("study_id", sa.Integer(), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("scenario", sa.String(length=64), nullable=False),
        sa.Column("config_overrides", sa.JSON(), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        sa.Column("is_practice", sa.Boolean(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("outcome", sa.String(length=64), nullable=True),
        sa.Column("metrics", sa.JSON(), nullable=True),
        sa.Column("started_at", _utc(), nullable=True),
        sa.Column("finished_at", _utc(), nullable=True),
        sa.CheckConstraint(
            "status IN ('pending', 'running', 'finished', 'aborted')",
            name=op.f("ck_runs_status"),
        ),
        sa.ForeignKeyConstraint(
            ["participant_id"],
            ["participants.id"],
            name=op.f("fk_runs_participant_id_participants"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["study_id"], ["studies.id"], name=op.f("fk_runs_study_id_studies"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_runs")),
        sa.UniqueConstraint(
            "participant_id", "position", name=op.f("uq_runs_participant_id_position")
        ),
    )
    op.create_index(op.f("ix_runs_study_id"), "runs", ["study_id"])
    op.create_table(
        "micro_conflicts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("conflict_index", sa.Integer(), nullable=False),
        sa.Column("started_at_sim", sa.Float(), nullable=False),
        sa.Column("n_games", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_micro_conflicts_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_micro_conflicts")),
        sa.UniqueConstraint(
            "run_id", "conflict_index", name=op.f("uq_micro_conflicts_run_id_conflict_index")
        ),
    )
    op.create_table(
        "decisions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("conflict_id", sa.Integer(), nullable=True),
        sa.Column("decision_index", sa.Integer(), nullable=False),
        sa.Column("conflict_index", sa.Integer(), nullable=False),
        sa.Column("game_index", sa.Integer(), nullable=False),
        sa.Column("sim_time", sa.Float(), nullable=False),
        sa.Column("n_opponents", sa.Integer(), nullable=False),
        sa.Column("opponents", sa.JSON(), nullable=False),
        *(sa.Column(name, sa.Float(), nullable=False) for name in FEATURES),
        sa.Column("label", sa.String(length=1), nullable=False),
        sa.Column("decided_by", sa.String(length=16), nullable=False),
        sa.Column("operator", sa.String(length=100), nullable=True),
        sa.Column("reaction_time_ms", sa.Float(), nullable=True),
        sa.Column("created_at", _utc(), nullable=False),
        sa.CheckConstraint(
            "decided_by IN ('human', 'model', 'bot')", name=op.f("ck_decisions_decided_by")
        ),
        sa.CheckConstraint("label IN ('C', 'D')", name=op.f("ck_decisions_label")),
        sa.ForeignKeyConstraint(
            ["conflict_id"],
            ["micro_conflicts.id"],
            name=op.f("fk_decisions_conflict_id_micro_conflicts"),
            ondelete="SET NULL",
        ),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_decisions_run_id_runs"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_decisions")),
        sa.UniqueConstraint(
            "run_id", "decision_index", name=op.f("uq_decisions_run_id_decision_index")
        ),
    )
    op.create_index(op.f("ix_decisions_conflict_id"), "decisions", ["conflict_id"])


def downgrade() -> None:
    op.drop_index(op.f("ix_decisions_conflict_id"), table_name="decisions")
    op.drop_table("decisions")
    op.drop_table("micro_conflicts")
    op.drop_index(op.f("ix_runs_study_id"), table_name="runs")
    op.drop_table("runs")
    op.drop_index(op.f("ix_participants_study_id"), table_name="participants")
    op.drop_table("participants")
    op.drop_table("studies")
