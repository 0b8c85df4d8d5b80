"""Migration 0005 on data made before it: studies get an owner, ``bot-`` labels the flag."""

from __future__ import annotations

from sqlalchemy import text

from study.db import make_engine, upgrade

NOW = "2026-12-01 12:00:00"


def test_existing_studies_go_to_the_first_admin_and_bot_labels_become_the_flag(
    db_url: str,
) -> None:
    upgrade(db_url, "0004")
    engine = make_engine(db_url)
    try:
        with engine.begin() as connection:
            for user_id, role in ((1, "experimenter"), (2, "admin"), (3, "admin")):
                connection.execute(
                    text(
                        "INSERT INTO users (id, email, password_hash, role, is_active,"
                        " created_at, password_changed_at) VALUES (:id, :email, 'x', :role,"
                        " :active, :now, :now)"
                    ),
                    {"id": user_id, "email": f"u{user_id}@example.org", "role": role,
                     "active": True, "now": NOW},
                )  # fmt: skip
            connection.execute(
                text(
                    "INSERT INTO studies (id, name, scenario_order, runs_per_scenario, practice,"
                    " instructions, consent_text, crowd_overrides, status, created_at, decider,"
                    " allow_override) VALUES (7, 's', '[\"a\"]', 1, :no, '', '', '{}', 'open',"
                    " :now, 'human', :no)"
                ),
                {"no": False, "now": NOW},
            )
            for pid, label in ((1, "bot-noisy-1"), (2, "PANEL-1"), (3, None)):
                connection.execute(
                    text(
                        "INSERT INTO participants (id, study_id, token_hash, external_label,"
                        " created_at) VALUES (:id, 7, :hash, :label, :now)"
                    ),
                    {"id": pid, "hash": f"{pid:064d}", "label": label, "now": NOW},
                )
        upgrade(db_url)
        with engine.connect() as connection:
            assert connection.execute(text("SELECT owner_id FROM studies")).scalar() == 2
            bots = connection.execute(text("SELECT id, is_bot FROM participants ORDER BY id"))
            assert [(pid, bool(flag)) for pid, flag in bots] == [(1, True), (2, False), (3, False)]
    finally:
        engine.dispose()
