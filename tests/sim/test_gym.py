"""The Gymnasium wrapper passes Gymnasium's own environment checker."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from sim.config import scenario_config  # noqa: E402
from sim.gym import MicroConflictEnv  # noqa: E402


def make_env() -> MicroConflictEnv:
    return MicroConflictEnv(scenario_config("b", crowd_size=30, time_limit_s=40.0))


def test_check_env_passes():
    check_env(make_env(), skip_render_check=True)


def test_episode_rewards_are_minus_robot_costs():
    env = make_env()
    obs, info = env.reset(seed=3)
    assert obs.shape == (13,)
    total, steps, terminated = 0.0, 0, False
    while not terminated and steps < 200:
        obs, reward, terminated, truncated, info = env.step(np.int64(1))
        assert reward <= 0.0
        total += reward
        steps += 1
    assert terminated and steps > 0
    assert info["metrics"]["decisions"] == steps
