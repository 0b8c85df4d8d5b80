"""Scripted bot operators behind the one decide(request) protocol."""

from __future__ import annotations

from dataclasses import replace

import pytest

from sim.features import DecisionRequest
from sim.operators import BestResponse, Noisy, Operator, Threshold, bot_operator
from tests.requests import decision_request


def request(**features: float) -> DecisionRequest:
    return decision_request(0.0, **features)


def test_best_response_assumes_a_dove_opponent():
    assert BestResponse().decide(request(RCC=1.0, RDC=0.0)) == "D"
    assert BestResponse().decide(request(RCC=1.0, RDC=5.0)) == "C"


def test_threshold_keeps_going_when_late_or_when_yielding_is_cheap_for_them():
    bot = Threshold(max_delay_s=6.0, max_odc=4.0)
    assert bot.decide(request(td=7.0, ODC=10.0)) == "D"
    assert bot.decide(request(td=1.0, ODC=2.0)) == "D"
    assert bot.decide(request(td=1.0, ODC=10.0)) == "C"


def game(run_seed: int, index: int) -> DecisionRequest:
    return replace(request(), seed=run_seed, decision_index=index)


def test_noisy_flips_at_its_rate_and_is_seeded_per_run():
    bot = Noisy(bot_operator("hawk"), p=0.3, seed=1)
    moves = [bot.decide(game(0, k)) for k in range(2000)]
    assert moves.count("C") / len(moves) == pytest.approx(0.3, abs=0.04)
    # A move depends on the run's seed, the game and the bot's parameters only: not on
    # what the bot decided before (run S of a batch is run S on its own).
    fresh = Noisy(bot_operator("hawk"), p=0.3, seed=1)
    # Mismatches are counted, not compared as lists: pytest's diff of two 2000-move lists
    # (untruncated under CI=true) is quadratic and ran for minutes when this fails.
    replayed = [fresh.decide(game(0, k)) for k in reversed(range(2000))][::-1]
    assert sum(a != b for a, b in zip(replayed, moves, strict=True)) == 0
    other_run = [bot.decide(game(5, k)) for k in range(200)]
    assert sum(a != b for a, b in zip(other_run, moves[:200], strict=True)) > 0
    assert fresh.decide(game(0, 7)) == fresh.decide(game(0, 7))


def test_every_bot_implements_the_protocol():
    for name in (
        "dove",
        "hawk",
        "best-response",
        "threshold",
        "noisy-best-response",
        "noisy:dove:0.5",
    ):
        bot = bot_operator(name, seed=2)
        assert isinstance(bot, Operator)
        assert bot.decide(request()) in ("C", "D")
    paper = bot_operator("paper-like:3", seed=5)
    assert paper.name == "paper-like-3" and paper.decide(request(td=30.0)) in ("C", "D")
    with pytest.raises(ValueError, match="participant number"):
        bot_operator("paper-like:x")
    with pytest.raises(ValueError, match="unknown operator"):
        bot_operator("nobody")
    with pytest.raises(ValueError, match="flip probability"):
        Noisy(bot_operator("dove"), p=1.5)
