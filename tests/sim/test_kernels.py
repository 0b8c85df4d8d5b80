"""The compiled kernels against the numpy reference they replaced, on random inputs.

They are written to give numpy's bits (same operation order, numpy's summation order);
the checks allow 1e-12 so a harmless reassociation would not fail them.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim import keep_clear, steering, zones
from sim.config import CrowdConfig, RobotConfig, ZoneConfig, scenario_config
from sim.crowd_games import pair_costs
from sim.lookahead import JointMoves, Scene, along_path, headings, roll_out
from sim.rollout import numpy_sum
from tests.sim import reference

EPS = 1e-12  # relative and absolute tolerance
CROWD, ROBOT = CrowdConfig(), RobotConfig()
ZONE_CONFIGS = [ZoneConfig(), ZoneConfig().robot_zones(), ZoneConfig(standing_share=0.3)]


def random_pairs(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    values = {
        "gap": rng.normal(0.4, 0.8, n),
        "heading": rng.uniform(-4.0, 4.0, n),
        "a_vel": rng.normal(0.0, 1.0, (n, 2)),
        "disp": rng.normal(0.0, 1.5, (n, 2)),
        "b_vel": rng.normal(0.0, 1.0, (n, 2)),
    }
    values["disp"][:5] = 0.0  # coincident agents
    values["a_vel"][5:10] = 0.0  # standing owners
    return values


@pytest.mark.parametrize("config", ZONE_CONFIGS)
def test_zone_charges_match_the_numpy_rule(config: ZoneConfig):
    v = random_pairs(np.random.default_rng(1), 20_000)
    gap, h, a_vel, disp, b_vel = v["gap"], v["heading"], v["a_vel"], v["disp"], v["b_vel"]
    got = zones.charged_cost(gap, h, a_vel, disp, b_vel, config)
    np.testing.assert_allclose(
        got, reference.charged_cost(gap, h, a_vel, disp, b_vel, config), rtol=EPS, atol=EPS
    )
    assert (got > 0).mean() > 0.2  # the inputs reach into the zones
    pairs = [
        ("intrusion_cost", (gap, h, a_vel, disp, config)),
        ("entering_share", (b_vel, disp, config)),
        ("movement_cone_cost", (a_vel, disp, config)),
        ("personal_space_cost", (gap, config)),
        ("rear_stretch", (h, disp, config.rear_factor)),
        ("contact_cost", (gap, config)),
    ]
    for name, args in pairs:
        np.testing.assert_allclose(
            getattr(zones, name)(*args), getattr(reference, name)(*args), rtol=EPS, atol=EPS
        )


def test_box_distances_and_broadcasting_match():
    rng = np.random.default_rng(2)
    box, circles = rng.normal(0, 1, (7, 1, 2)), rng.normal(0, 1, (7, 30, 2))
    heading = rng.uniform(-3, 3, (7, 1))
    got = zones.box_circle_distance(box, heading, 0.455, 0.25, circles, 0.25)
    want = reference.box_circle_distance(box, heading, 0.455, 0.25, circles, 0.25)
    assert got.shape == (7, 30)
    np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)


def crowd_state(rng: np.random.Generator, rows: int, n: int) -> dict[str, np.ndarray]:
    pos = rng.uniform((0.0, 0.0), (12.0, 8.0), (rows, n, 2))
    return {
        "pos": pos,
        "intended": rng.normal(0.0, 1.0, (rows, n, 2)),
        "vel": rng.normal(0.0, 1.0, (rows, n, 2)),
        "robot": rng.uniform((0.0, 0.0), (12.0, 8.0), (rows, 2)),
        "robot_vel": rng.normal(0.0, 0.7, (rows, 2)),
        "horizon": rng.choice([CROWD.anticipation_time, 0.5], (rows, n)),
    }


@pytest.mark.parametrize("rows", [1, 6])
def test_avoidance_forces_match(rows: int):
    rng = np.random.default_rng(3 + rows)
    s = crowd_state(rng, rows, 25)
    pos, intended, vel = s["pos"], s["intended"], s["vel"]
    if rows == 1:  # the world's one crowd (pairs within reach), and the roll-outs' batch
        pos, intended, vel = pos[0], intended[0], vel[0]
    got = steering.pedestrian_push(pos, intended, vel, CROWD.radius, CROWD)
    want = reference.pedestrian_push(pos, intended, vel, CROWD.radius, CROWD)
    np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)
    assert np.abs(want).max() > 0.1
    robot, robot_vel, horizon = s["robot"], s["robot_vel"], s["horizon"]
    if rows == 1:
        robot, robot_vel, horizon = robot[0], robot_vel[0], horizon[0]
    args = (pos, intended, robot, robot_vel, 0.455, CROWD.radius, horizon, CROWD)
    np.testing.assert_allclose(
        steering.robot_push(*args), reference.robot_push(*args), rtol=EPS, atol=EPS
    )


def test_closest_approach_matches():
    rng = np.random.default_rng(4)
    rel, rel_vel = rng.normal(0, 1, (500, 2)), rng.normal(0, 1, (500, 2))
    for got, want in zip(
        steering.closest_approach(rel, rel_vel, 1.5, 0.5),
        reference.closest_approach(rel, rel_vel, 1.5, 0.5),
        strict=True,
    ):
        np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)


def test_velocity_rules_and_the_safety_layer_match():
    rng = np.random.default_rng(5)
    s = crowd_state(rng, 4, 30)
    walking = rng.random(30) < 0.8
    factor, aside = rng.uniform(0.3, 1.0, (4, 30)), rng.normal(0, 0.6, (4, 30, 2))
    push = rng.normal(0, 2, (4, 30, 2))
    targets = steering.crowd_targets(s["intended"], factor, aside, push, CROWD)
    want_t = reference.crowd_targets(s["intended"], factor, aside, push, CROWD)
    np.testing.assert_allclose(targets, want_t, rtol=EPS, atol=EPS)
    slow = s["vel"] * 0.05  # some dwellers below the stop speed
    for vel in (s["vel"] * 2.0, slow):
        got = steering.relaxed_velocities(vel, targets, walking, 1 / 30, CROWD)
        want = reference.relaxed_velocities(vel, targets, walking, 1 / 30, CROWD)
        np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)
    direction = rng.normal(0, 1, (4, 2))
    direction /= np.hypot(direction[:, 0], direction[:, 1])[:, None]
    got = steering.safety_factor(s["robot"], direction, s["pos"], CROWD.radius, ROBOT)
    want = reference.safety_factor(s["robot"], direction, s["pos"], CROWD.radius, ROBOT)
    np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)
    one = steering.safety_factor(s["robot"][0], direction[0], s["pos"][0], CROWD.radius, ROBOT)
    assert float(one) == pytest.approx(float(want[0]), abs=1e-12)
    vel = s["vel"] * 0.04 * rng.integers(0, 3, (4, 30, 1))  # some below the moving speed
    np.testing.assert_allclose(
        headings(vel, factor), reference.headings(vel, factor), rtol=EPS, atol=EPS
    )


def random_flow(rng: np.random.Generator, targets: int) -> np.ndarray:
    angle = rng.uniform(-np.pi, np.pi, (targets, 48, 32))
    flow = np.stack([np.cos(angle), np.sin(angle)], -1).astype(np.float32)
    flow[:, :4] = 0.0  # cells with no route
    return flow


def test_routes_match():
    rng = np.random.default_rng(6)
    flow = random_flow(rng, 5)
    pos = rng.uniform(-1.0, 13.0, (3, 40, 2))  # some off the grid: clamped to its edge
    target, pref = rng.integers(0, 5, 40), rng.uniform(0.8, 1.8, 40)
    walking = rng.random(40) < 0.8
    for p in (pos, pos[0]):
        got = steering.desired_velocities(flow, 0.25, target, p, pref, walking)
        want = reference.desired_velocities(flow, 0.25, target, p, pref, walking)
        np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)


def test_paths_match():
    rng = np.random.default_rng(7)
    path = np.cumsum(rng.uniform(0.0, 0.5, (30, 2)), axis=0)
    distances = rng.uniform(-1.0, 25.0, 200)
    for p in (path, path[:1], np.repeat(path[:1], 3, axis=0)):  # a point: no length
        for got, want in zip(
            along_path(p, distances), reference.along_path(p, distances), strict=True
        ):
            np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)


def random_scene(rng: np.random.Generator, n: int) -> Scene:
    robot = np.array([6.0, 4.0])
    path = robot + np.cumsum(rng.uniform(-0.1, 0.5, (12, 2)), axis=0)
    pos = robot + rng.normal(0.0, 2.5, (n, 2))
    return Scene(
        robot_pos=robot,
        robot_heading=float(rng.uniform(-np.pi, np.pi)),
        robot_path=np.vstack([robot, path]),
        ped_pos=pos,
        ped_vel=rng.normal(0.0, 0.9, (n, 2)),
        ped_heading=rng.uniform(-np.pi, np.pi, n),
        ped_target=rng.integers(0, 4, n),
        ped_pref_speed=rng.uniform(0.8, 1.8, n),
        ped_walking=rng.random(n) < 0.85,
        ped_factor=rng.choice([1.0, 0.85], n),
        ped_aside=rng.normal(0.0, 0.3, (n, 2)),
        ped_yield_left=rng.choice([0.0, 0.4, 1.0], n),
        ped_defy_left=rng.choice([0.0, 0.7], n),
        flow=random_flow(rng, 4),
        resolution=0.25,
        crowd=CROWD,
        robot=ROBOT,
    )


def random_moves(rng: np.random.Generator, scene: Scene, rows: int) -> JointMoves:
    n = scene.size
    return JointMoves(
        robot_d=rng.random(rows) < 0.5,
        factor=np.where(rng.random((rows, n)) < 0.3, CROWD.yield_speed_factor, scene.ped_factor),
        aside=rng.normal(0.0, 0.6, (rows, n, 2)),
        yield_left=rng.choice([0.0, 1.0, 0.3], (rows, n)),
        defy_left=rng.choice([0.0, 1.0], (rows, n)),
    )


@pytest.mark.parametrize("seed", range(6))
def test_rollouts_match_the_numpy_integration(seed: int):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(1, 30))
    scene = random_scene(rng, n)
    rows = int(rng.choice([1, 4, 8, 16]))
    moves = random_moves(rng, scene, rows)
    opponents = sorted(rng.choice(n, size=min(n, int(rng.integers(0, 4))), replace=False).tolist())
    zone_config = ZONE_CONFIGS[seed % 3]
    substeps = int(rng.choice([1, 2]))
    got = roll_out(scene, moves, opponents, zone_config, 1.0, 10, substeps)
    want = reference.roll_out(scene, moves, opponents, zone_config, 1.0, 10, substeps)
    fields = ["robot_social", "robot_per_ped", "ped_into_robot", "opponent_social"]
    fields += ["robot_delay", "opponent_delay"]
    for name, value in zip(fields, want, strict=True):
        np.testing.assert_allclose(getattr(got, name), value, rtol=EPS, atol=EPS, err_msg=name)


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 15, 16, 17, 40, 127, 128, 129, 200, 300])
def test_sums_follow_numpys_order(n: int):
    values = np.random.default_rng(n).normal(size=n) * 10.0 ** np.arange(n) % 7
    assert numpy_sum(values) == values.sum()  # bit for bit


@pytest.mark.parametrize("rows", [0, 5])
def test_keeping_clear_of_the_robot_matches(rows: int):
    rng = np.random.default_rng(8 + rows)
    lead = (rows,) if rows else ()
    pos, vel = rng.uniform(-1.5, 1.5, (*lead, 300, 2)), rng.normal(0, 1, (*lead, 300, 2))
    robot, robot_vel = rng.normal(0, 0.2, (*lead, 2)), rng.normal(0, 1, (*lead, 2))
    heading = rng.uniform(-3, 3, lead) if rows else 0.7
    args = (robot, heading, 0.455, 0.25, pos, 0.25)
    for got, want in zip(
        keep_clear.box_gap_and_normal(*args), reference.box_gap_and_normal(*args), strict=True
    ):
        np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)
    step = (vel, pos, robot, robot_vel, heading, 0.455, 0.25, 0.25, 1 / 30)
    want = reference.keep_clear_of_robot(*step)
    assert (want != vel).any()  # some steps into the box were taken out
    np.testing.assert_allclose(keep_clear.keep_clear_of_robot(*step), want, rtol=EPS, atol=EPS)


def test_the_crowds_pair_games_are_priced_as_before():
    rng = np.random.default_rng(10)
    pa, pb = rng.uniform(0, 3, (2000, 2)), rng.uniform(0, 3, (2000, 2))
    va, vb = rng.normal(0, 1, (2000, 2)), rng.normal(0, 1, (2000, 2))
    va[:50] = 0.01  # standing: they keep their heading
    ha, hb = rng.uniform(-3, 3, 2000), rng.uniform(-3, 3, 2000)
    config = scenario_config("b")
    want = reference.pair_costs(pa, pb, va, vb, ha, hb, config)
    assert (want > 0).mean() > 0.2
    got = pair_costs(pa, pb, va, vb, ha, hb, config)
    np.testing.assert_allclose(got, want, rtol=EPS, atol=EPS)
