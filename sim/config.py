"""Frozen configuration of a world; every number of the model lives here (SI units)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from importlib import resources
from typing import Any

FOOT = 0.3048  # m


@dataclass(frozen=True)
class ZoneConfig:
    """Social zones of an agent (DESIGN §2.3)."""

    personal_distance: float = 1.5 * FOOT  # m, r_p
    social_distance: float = 4.0 * FOOT  # m, r_s
    rear_factor: float = 1.5  # distance behind an agent is stretched by this
    contact_cost: float = 100.0  # c_contact
    personal_cost: float = 10.0  # c_personal at d = 0
    cone_cost: float = 5.0  # c_cone at the apex
    cone_time: float = 3.0  # s of movement at current speed = cone radius
    cone_half_angle: float = math.radians(30.0)  # rad
    cone_min_speed: float = 0.1  # m/s; slower agents have no cone
    # Who pays (DESIGN §2.3, "entering is an act"): an intrusion of b into a's zones is
    # charged to b in proportion to b's own closing speed toward a, in full from this speed.
    full_charge_speed: float = 0.5  # m/s
    standing_share: float = 0.0  # share still charged to a b that does not close in (0: paper)
    robot_space_scale: float = (
        0.5  # the robot's personal and social distances, relative to a person's
    )

    def robot_zones(self) -> ZoneConfig:
        """The zones the robot owns: a person's, with its personal space scaled."""
        return replace(
            self,
            personal_distance=self.personal_distance * self.robot_space_scale,
            social_distance=self.social_distance * self.robot_space_scale,
        )


@dataclass(frozen=True)
class MissionConfig:
    """Mission cost of delay (DESIGN §2.4)."""

    urgent: bool = True
    weight: float = 1.0  # cost per s of delay (w)
    urgency_time: float = 20.0  # s, T of the escalating urgent cost


@dataclass(frozen=True)
class GameConfig:
    """Micro-conflict games (DESIGN §2.5)."""

    tau: float = 1.0  # s a game lasts
    samples: int = 10  # look-ahead samples per game
    max_opponents: int = 3  # n - 1 at most; 2^(n-1) roll-outs per robot move
    max_games: int = 8  # the paper saw 2–8 games; a conflict unresolved after 8 is closed
    nd_radius: float = 3.0  # m, the d of Nd
    detection_interval: float = 0.2  # s between checks for a new conflict
    detection_radius: float = 4.0  # m, pedestrians farther from the robot are never opponents
    crowd_game_interval: float = 0.5  # s between checks for pedestrian-pedestrian games
    crowd_game_radius: float = 2.5  # m
    first_game_after_s: float = 1.0  # s; the robot starts moving and sensing at t = 0
    rollout_substeps: int = 1  # integration steps per look-ahead sample when pricing a game


@dataclass(frozen=True)
class CrowdConfig:
    """Pedestrians of the market (DESIGN §2.2, §2.5)."""

    size: int = 15
    radius: float = 0.25  # m
    speed_mean: float = 1.3  # m/s
    speed_sd: float = 0.2  # m/s
    speed_min: float = 0.8  # m/s
    speed_max: float = 1.8  # m/s
    dwell_min: float = 5.0  # s
    dwell_max: float = 30.0  # s
    shops_per_visit_max: int = 4  # shops visited before leaving through a gate
    avoidance_range: float = 0.6  # m of predicted gap within which pedestrians avoid each other
    avoidance_strength: float = 1.6  # m/s^2 at contact
    robot_avoidance_strength: float = 6.0  # m/s^2 at contact; pedestrians see the robot
    robot_avoidance_decay: float = (
        0.2  # m, e-folding gap of that force (squeezing past is possible)
    )
    robot_avoidance_range: float = 1.2  # m of predicted gap within which the robot is avoided
    anticipation_time: float = 1.5  # s; pedestrians avoid where the robot will be, up to this
    defiant_anticipation: float = 1.5  # s; the same while playing D against the robot
    yield_speed_factor: float = 0.3  # share of its speed a pedestrian keeps while giving way
    step_aside_speed: float = 0.6  # m/s sideways, away from the robot's line, while giving way
    crowd_yield_factor: float = 0.85  # share of its speed kept when yielding to a pedestrian
    noise: float = 0.15  # m/s, bounded rationality in steering
    relaxation_time: float = 0.4  # s, how fast velocity follows the desired one
    # Strategy mix for games (weights; normalised when drawn).
    strategy_mix: tuple[tuple[str, float], ...] = (
        ("quantal", 0.3),
        ("fictitious", 0.2),
        ("nash", 0.15),
        ("dove", 0.1),
        ("hawk", 0.05),
        ("status", 0.2),
    )
    rationality: float = 0.5  # 1/cost, logit lambda of quantal response
    dove_prior: float = 0.7  # prior belief that the robot gives way
    robot_status: float = 0.4  # the robot's perceived social status in [0, 1]
    # Nobody waits for ever: after this many games in a row of one conflict in which both
    # the pedestrian and the robot gave way, the pedestrian walks on (D) in the next one,
    # whatever its strategy (0: no limit).
    patience_games: int = 2


@dataclass(frozen=True)
class RobotConfig:
    """The robot, calibrated on BigDog (DESIGN §2.2)."""

    length: float = 0.91  # m
    width: float = 0.5  # m
    cruise_speed: float = 1.0  # m/s
    grid_resolution: float = 0.25  # m per navigation cell
    replan_interval: float = 0.4  # s between D* Lite repairs (0.4 m at cruise speed)
    crowd_cell_cost: float = 2.0  # extra traversal cost of cells next to a pedestrian
    crowd_cell_radius: float = 0.6  # m around a pedestrian that costs extra
    lookahead: float = 0.75  # m, path-following carrot distance
    goal_tolerance: float = 0.5  # m
    dweller_cell_cost: float = 12.0  # extra cost of cells next to a dwelling shopper (an obstacle)
    dweller_cell_radius: float = 0.9  # m around a dwelling shopper that costs extra
    safety_stop_gap: float = 0.25  # m; the safety layer stops the robot at this gap ahead
    safety_slow_gap: float = 1.5  # m; below this gap ahead the robot slows down linearly
    safety_margin: float = 0.05  # m beside the robot's width that counts as "in its way"


@dataclass(frozen=True)
class WorldConfig:
    """Everything a World is built from (one step, no set-up afterwards)."""

    scenario: str = "a"
    description: str = ""
    map_name: str = "bazaar"
    dt: float = 1.0 / 30.0  # s per physics step
    time_limit_s: float = 240.0  # s; the crossing is abandoned after this
    warmup_s: float = 10.0  # s the crowd walks (and plays) before the robot starts, clock at 0
    crowd: CrowdConfig = field(default_factory=CrowdConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    zones: ZoneConfig = field(default_factory=ZoneConfig)
    mission: MissionConfig = field(default_factory=MissionConfig)
    game: GameConfig = field(default_factory=GameConfig)

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["crowd"]["strategy_mix"] = [list(p) for p in self.crowd.strategy_mix]
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> WorldConfig:
        parts = {
            "crowd": CrowdConfig,
            "robot": RobotConfig,
            "zones": ZoneConfig,
            "mission": MissionConfig,
            "game": GameConfig,
        }
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in parts:
                section = dict(value)
                if key == "crowd" and "strategy_mix" in section:
                    section["strategy_mix"] = tuple(
                        (str(n), float(w)) for n, w in section["strategy_mix"]
                    )
                kwargs[key] = _build(parts[key], section, key)
            else:
                kwargs[key] = value
        return _build(cls, kwargs, "world")


def _build(kind: Any, values: dict[str, Any], where: str) -> Any:
    known = {f.name for f in fields(kind)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown {where} setting(s): {', '.join(unknown)}")
    return kind(**values)


SCENARIOS = ("a", "b", "c", "d")

# Short names accepted as overrides by scenario_config, mapped to (section, field).
OVERRIDES: dict[str, tuple[str, str]] = {
    "crowd_size": ("crowd", "size"),
    "urgent": ("mission", "urgent"),
    "robot_status": ("crowd", "robot_status"),
    "cruise_speed": ("robot", "cruise_speed"),
    "tau": ("game", "tau"),
}


def available_scenarios() -> list[str]:
    folder = resources.files("sim") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def scenario_config(name: str, **overrides: Any) -> WorldConfig:
    """The preset of scenario ``name`` (sim/scenarios/NAME.json) with optional overrides.

    Overrides are top-level WorldConfig fields (``time_limit_s=120``) or the short names of
    ``OVERRIDES`` (``crowd_size=40``, ``urgent=False``).
    """
    path = resources.files("sim") / "scenarios" / f"{name}.json"
    if not path.is_file():
        known = ", ".join(available_scenarios())
        raise ValueError(f"unknown scenario {name!r}; known: {known}")
    config = WorldConfig.from_json(json.loads(path.read_text()))
    return with_overrides(config, **overrides)


def with_overrides(config: WorldConfig, **overrides: Any) -> WorldConfig:
    """A new config with the given short-name or top-level overrides applied."""
    top = {f.name for f in fields(WorldConfig)}
    for key, value in overrides.items():
        if key in OVERRIDES:
            section, attr = OVERRIDES[key]
            part = replace(getattr(config, section), **{attr: value})
            config = replace(config, **{section: part})
        elif key in top and key not in {"crowd", "robot", "zones", "mission", "game"}:
            config = replace(config, **{key: value})
        else:
            known = ", ".join(sorted(set(OVERRIDES) | top))
            raise ValueError(f"unknown scenario override {key!r}; known: {known}")
    if config.crowd.size < 0:
        raise ValueError("crowd_size must be >= 0")
    if config.time_limit_s <= 0:
        raise ValueError("time_limit_s must be > 0")
    return config
