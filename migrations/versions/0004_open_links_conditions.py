"""Studies: an open link (hashed token) and the decider condition (human or a model).

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-12
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("studies") as batch:
        batch.add_column(sa.Column("open_token_hash", sa.String(length=64), nullable=True))
        batch.add_column(
            sa.Column("decider", sa.String(length=16), server_default="human", nullable=False)
        )
        batch.add_column(sa.Column("decider_model_id", sa.Integer(), nullable=True))
        batch.add_column(
            sa.Column("allow_override", sa.Boolean(), server_default=sa.false(), nullable=False)
        )
        batch.create_unique_constraint(op.f("uq_studies_open_token_hash"), ["open_token_hash"])
        batch.create_index(op.f("ix_studies_decider_model_id"), ["decider_model_id"])
        batch.create_foreign_key(
            op.f("fk_studies_decider_model_id_models"),
            "models",
            ["decider_model_id"],
            ["id"],
            ondelete="SET NULL",
        )
        batch.create_check_constraint(op.f("ck_studies_decider"), "decider IN ('human', 'model')")


def downgrade() -> None:
    with op.batch_alter_table("studies") as batch:
        batch.drop_constraint(op.f("ck_studies_decider"), type_="check")
        batch.drop_constraint(op.f("fk_studies_decider_model_id_models"), type_="foreignkey")
        batch.drop_index(op.f("ix_studies_decider_model_id"))
        batch.drop_constraint(op.f("uq_studies_open_token_hash"), type_="unique")
        batch.drop_column("allow_override")
        batch.drop_column("decider_model_id")
        batch.drop_column("decider")
        batch.drop_column("open_token_hash")
