"""giveway's simulation: a robot crossing a busy market, micro-conflicts as games.

Usable without any server::

    from sim import World, scenario_config
    world = World(scenario_config("b"))
    world.reset(seed=1)
    event = world.advance()          # a DecisionRequest, or EpisodeEnd
    world.decide("C")
"""

from sim.config import WorldConfig, scenario_config, with_overrides
from sim.features import CONTEXT_COLUMNS, FEATURE_NAMES, DecisionRequest, Move
from sim.operators import Operator, bot_operator
from sim.runner import replay, run_episode
from sim.world import EpisodeEnd, World

__all__ = [
    "CONTEXT_COLUMNS",
    "FEATURE_NAMES",
    "DecisionRequest",
    "EpisodeEnd",
    "Move",
    "Operator",
    "World",
    "WorldConfig",
    "bot_operator",
    "replay",
    "run_episode",
    "scenario_config",
    "with_overrides",
]
