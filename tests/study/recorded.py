"""Decision data recorded the way a study records it: bot participants play through LiveRun."""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker

from sim import EpisodeEnd
from sim.operators import bot_operator
from study import LiveRun, create_participants, create_study, current_run, get_participant

# Short crossings that still meet pedestrians: a few of them, a short time limit.
SHORT_RUNS = {"*": {"crowd_size": 40, "time_limit_s": 30.0}}


def record_bot_study(
    sessions: sessionmaker[Session],
    *,
    scenarios: tuple[str, ...] = ("a", "b", "d"),
    participants: int = 4,
    operator: str = "noisy:threshold:0.2",
) -> int:
    """A study whose bot participants played every run with ``operator``; its id."""
    with sessions() as session:
        created = create_study(
            session,
            name="recorded by bots",
            scenarios=list(scenarios),
            practice=False,
            crowd_overrides=SHORT_RUNS,
        )
        labels = [f"bot-{operator}-{i}" for i in range(participants)]
        people = create_participants(
            session, study_id=created.id, n=participants, external_labels=labels, is_bot=True
        )
        ids = [person.id for person, _ in people]
    for index, participant_id in enumerate(ids):
        bot = bot_operator(operator, seed=index)
        while True:
            with sessions() as session:
                participant = get_participant(session, participant_id=participant_id)
                run = current_run(session, participant=participant)
            if run is None:
                break
            live = LiveRun.open(sessions, run.id)
            while not isinstance(event := live.advance(), EpisodeEnd):
                assert event is not None
                live.submit(
                    event.decision_index, bot.decide(event), decided_by="bot", operator=bot.name
                )
    return created.id
