"""A Gymnasium environment over the micro-conflicts (optional extra ``giveway[gym]``).

Each step is one game: the action is the robot's move (0 = C, 1 = D), the observation the
13 features of the next game, the reward minus the robot's cost of the game it played
(given the principal opponent's drawn move).  An episode is one crossing.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sim.config import WorldConfig, scenario_config
from sim.features import FEATURE_NAMES, DecisionRequest
from sim.world import World

MOVES = ("C", "D")


class MicroConflictEnv(gym.Env[np.ndarray, np.int64]):
    """The robot's games of a crossing as a sequential decision problem."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, config: WorldConfig | None = None, scenario: str = "b") -> None:
        self.config = config if config is not None else scenario_config(scenario)
        self.action_space = spaces.Discrete(2)
        self.observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(len(FEATURE_NAMES),), dtype=np.float64
        )
        self._world: World | None = None
        self._request: DecisionRequest | None = None

    def _observe(self) -> np.ndarray:
        if self._request is None:
            return np.zeros(len(FEATURE_NAMES))
        return self._request.feature_vector()

    def _next_game(self) -> None:
        assert self._world is not None
        event = self._world.advance()
        self._request = event if isinstance(event, DecisionRequest) else None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        world_seed = int(self.np_random.integers(0, 2**31 - 1))
        self._world = World(self.config).reset(seed=world_seed)
        self._next_game()
        return self._observe(), {"seed": world_seed}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._world is None:
            raise RuntimeError("call reset() first")
        if self._request is None:  # the crossing had no (more) games
            return self._observe(), 0.0, True, False, {"metrics": self._world.metrics()}
        move = MOVES[int(action)]
        game = self._world.episode.game
        assert game is not None
        principal_move = game.opponent_moves[0]
        cost = float(game.robot[MOVES.index(move), MOVES.index(principal_move)])
        self._world.decide(move)
        self._next_game()
        terminated = self._request is None
        info: dict[str, Any] = {"opponent_move": principal_move}
        if terminated:
            info["metrics"] = self._world.metrics()
        return self._observe(), -cost, terminated, False, info
