"""The errors the study services raise; the server maps each to a clear status code.

Nothing stored changes when one of them is raised.
"""

from __future__ import annotations


class StudyError(Exception):
    """Base class of every error the study services raise on purpose."""


class NotFound(StudyError, LookupError):
    """No study, participant or run with that id or token (HTTP 404)."""


class StudyClosed(StudyError):
    """The study no longer accepts participants or runs (HTTP 409)."""


class InvalidStudy(StudyError, ValueError):
    """A study definition that cannot be run: unknown scenario, bad overrides (HTTP 422)."""


class InvalidDecision(StudyError, ValueError):
    """A malformed decision: a move other than C/D, an unknown decider, bad numbers (HTTP 422)."""


class NotPending(StudyError):
    """No game of this run waits for a move (HTTP 409)."""


class RunFinished(NotPending):
    """The run is finished or aborted: it takes no more decisions (HTTP 409)."""


class WrongGame(StudyError):
    """A game waits, but not the one the decision names (HTTP 409)."""


class DecisionConflict(StudyError):
    """The game was already decided with the other move; the stored decision stands (HTTP 409)."""


class LeaseLost(StudyError):
    """Another server process took over the run (study/leases.py): this one must stop
    driving it; nothing was stored (the WebSocket closes with 4409)."""
