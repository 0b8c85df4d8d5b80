"""Hardening (issue 12): study owners and collaborators, a bot flag, a participant cap.

Existing studies go to the first admin (studies kept no creator before this revision;
with no admin, the first user; with no user, no owner: admins only). Participants
labelled ``bot-…`` (how bots were marked until now) get ``is_bot``.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("studies") as batch:
        batch.add_column(sa.Column("owner_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("max_participants", sa.Integer(), nullable=True))
        batch.create_index(op.f("ix_studies_owner_id"), ["owner_id"])
        batch.create_foreign_key(
            op.f("fk_studies_owner_id_users"), "users", ["owner_id"], ["id"], ondelete="SET NULL"
        )
        batch.create_check_constraint(op.f("ck_studies_max_participants"), "max_participants >= 1")
    with op.batch_alter_table("participants") as batch:
        batch.add_column(
            sa.Column("is_bot", sa.Boolean(), server_default=sa.false(), nullable=False)
        )
        batch.add_column(sa.Column("released_at", sa.DateTime(timezone=True), nullable=True))
    op.create_table(
        "study_collaborators",
        sa.Column("study_id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("added_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["study_id"], ["studies.id"], name=op.f("fk_study_collaborators_study_id_studies"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_study_collaborators_user_id_users"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("study_id", "user_id", name=op.f("pk_study_collaborators")),
    )  # fmt: skip
    op.create_index(
        op.f("ix_study_collaborators_user_id"), "study_collaborators", ["user_id"], unique=False
    )
    _give_studies_an_owner()
    op.execute(sa.text("UPDATE participants SET is_bot = :yes WHERE external_label LIKE 'bot-%'")
               .bindparams(yes=True))  # fmt: skip


def _give_studies_an_owner() -> None:
    connection = op.get_bind()
    users = sa.table("users", sa.column("id"), sa.column("role"))
    first_admin = connection.execute(
        sa.select(users.c.id).where(users.c.role == "admin").order_by(users.c.id).limit(1)
    ).scalar()
    owner = (
        first_admin
        or connection.execute(sa.select(users.c.id).order_by(users.c.id).limit(1)).scalar()
    )
    if owner is not None:
        studies = sa.table("studies", sa.column("owner_id"))
        connection.execute(sa.update(studies).values(owner_id=owner))


def downgrade() -> None:
    op.drop_index(op.f("ix_study_collaborators_user_id"), table_name="study_collaborators")
    op.drop_table("study_collaborators")
    with op.batch_alter_table("participants") as batch:
        batch.drop_column("released_at")
        batch.drop_column("is_bot")
    with op.batch_alter_table("studies") as batch:
        batch.drop_constraint(op.f("ck_studies_max_participants"), type_="check")
        batch.drop_constraint(op.f("fk_studies_owner_id_users"), type_="foreignkey")
        batch.drop_index(op.f("ix_studies_owner_id"))
        batch.drop_column("max_participants")
        batch.drop_column("owner_id")
