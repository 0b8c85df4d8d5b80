"""Online panels (issue 14): a study's panel_param, completion_url, return_url and
idle reminder.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("studies") as batch:
        batch.add_column(
            sa.Column("panel_param", sa.String(length=64), server_default="label", nullable=False)
        )
        batch.add_column(sa.Column("completion_url", sa.String(length=2000), nullable=True))
        batch.add_column(sa.Column("return_url", sa.String(length=2000), nullable=True))
        batch.add_column(
            sa.Column("idle_reminder_s", sa.Integer(), server_default="30", nullable=False)
        )
        batch.create_check_constraint(op.f("ck_studies_idle_reminder_s"), "idle_reminder_s >= 0")


def downgrade() -> None:
    with op.batch_alter_table("studies") as batch:
        batch.drop_constraint(op.f("ck_studies_idle_reminder_s"), type_="check")
        batch.drop_column("idle_reminder_s")
        batch.drop_column("return_url")
        batch.drop_column("completion_url")
        batch.drop_column("panel_param")
